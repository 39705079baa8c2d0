%
(drill-offsets.nc: a hole pattern drilled in G55, whose origin G10 L2 sets: G81 with G99 and)
(an L repeat in G91, then G83 pecks with G98; each rapid of a cycle is a dense section of)
(its own, each feed move a section from rest to rest, the dwell-free cycles as LinuxCNC makes them)
G21 G90 G17 G94
G10 L2 P2 X20 Y10 Z0
G55
G0 X0 Y0 Z5
S1000 M3
F120
G99 G81 X0 Y0 Z-2 R1
X10
G91 X10 R-4 Z-3 L2
G90 G98 G83 X0 Y10 Z-4 R1 Q1.5
G80
G0 Z5
M5
M30
%
