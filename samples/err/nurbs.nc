; expect: 6:1: error: G6.2 knots (K) must not decrease
; expect: 13:1: error: the first G6.2 control point is not the current position (7.0711 mm away)
; expect: 17:1: error: G5.2 NURBS block not closed with G5.3 before this block
G21 G90 G17
G0 X0 Y0 Z0
G6.2 P3 K0 X0 Y0 R1 F600
K0 X1 Y1 R1
K0 X2 Y0 R1
K2 X3 Y1 R1
K1
K1
K1
G6.2 P3 K0 X5 Y5 R1
G0 X0 Y0
G5.2 P1 L3
X0 Y1 P1
G1 X5
M30
