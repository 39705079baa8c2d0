%
(short-cuts.nc: short cuts with rapids between them, as a drilling or engraving job)
G21 G90 G17 G94
G0 X0 Y0 Z2
G1 Z-0.5 F300
G1 X2 F600
G0 Z2
G0 X10 Y3
G1 Z-0.5 F300
G1 Y5 F600
G0 Z2
G0 X-5 Y8
G1 Z-0.5 F300
G1 X-7 Y10 F600
G0 Z2
G0 X0 Y0
M30
%
