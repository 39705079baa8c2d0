%
(plunge-cut-retract.nc: the pattern of every job that plunges, cuts at a constant Z and)
(retracts, at feeds in the Stribeck band: plunge at 2 mm/s, a circle at 1 mm/s while Z)
(stands, a retract at 2 mm/s; the rapids between are dense sections of their own)
G21 G90 G17 G94
G0 X-10 Y0 Z5
G0 Z1
G1 Z0 F120
G2 X10 Y0 I10 J0 F60
G2 X-10 Y0 I-10 J0
G1 Z1 F120
G0 Z5
M30
%
