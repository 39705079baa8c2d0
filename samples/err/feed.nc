; expect: 5:1: error: Cannot do G1 with zero feed rate
; expect: 6:1: error: F word missing with inverse time G1 move
; expect: 8:1: error: G4 without a P word (the dwell time in seconds)
G21 G90 G0 X0 Y0 Z0
G1 X10
G93 G1 X20
G1 X30 F2
G4
M30
