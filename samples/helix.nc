(helix.nc: helical bore of a 20 mm hole with a 6 mm end mill, centre X0 Y0)
(tool centre on a 7 mm radius circle, 1 mm pitch, 5 turns to Z-5, then one flat turn)
G21 G90 G17 G94
S10000 M3
G0 X7 Y0 Z2
G1 Z0 F300
G3 X7 Y0 Z-5 I-7 J0 P5 F900
G3 X7 Y0 I-7 J0
G1 X0 Y0 F600
G0 Z5
M5
M30
