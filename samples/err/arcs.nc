; expect: 7:1: error: Radius to end of arc differs from radius to start: start=(X0.0000,Y0.0000) center=(X24.9857,Y0.0000) end=(X50.0000,Y0.0000) r1=24.9857 r2=25.0143 abs_err=0.0286 rel_err=0.1143%
; expect: 8:1: error: Arc radius too small to reach end point: R4 is less than half the chord (5.0000)
; expect: 10:14: error: K word given for arc in XY plane
; expect: 11:1: error: R, I, J and K words all missing for arc
G21 G90 G17 F100
G0 X0 Y0 Z0
G2 X50 Y0 I24.9857
G2 X10 Y0 R4
G3 X10 Y0 R5
G2 X20 Y0 I5 K1
G2 X30 Y0
M30
