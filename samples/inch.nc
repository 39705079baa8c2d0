(inch.nc: a G20 job at four decimals; its dense sections are written in mm, 0.1 um steps)
G20 G90 G17 G94
G0 X0 Y0 Z0.1
G1 Z-0.02 F4
G1 X1.0 F30
G2 X1.5 Y0.5 I0 J0.5
G1 Y1.0 F12
G1 X0.2 F40
G3 X0 Y0.8 I0 J-0.2
G1 Y0 F30
G0 Z0.1
M30
