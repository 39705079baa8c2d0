; expect: 9:1: error: G73: chip-break peck drilling not supported
; expect: 10:1: error: G41: cutter radius compensation not supported
; expect: 11:8: error: rotary axis word A45 in a feed move: rotary axes are not supported yet
; expect: 12:1: error: G16: polar coordinates not supported
; expect: 13:1: error: G38.2: probing not supported
; expect: 14:1: error: subprogram calls (M98) are not supported
G21 G90 F100
G0 X0 Y0 Z5
G73 X10 Y10 Z-2 R1
G41 D1 G1 X20
G1 X30 A45
G16
G38.2 Z-10
M98 P100
M30
