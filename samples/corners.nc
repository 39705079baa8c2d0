(corners.nc: a polyline with sharp corners: a five-pointed star and a zigzag)
G21 G90 G17 G94
G0 X50 Y90 Z0
(star: 36 degree corners)
G1 X73.511 Y17.639 F3000
G1 X11.958 Y62.361
G1 X88.042 Y62.361
G1 X26.489 Y17.639
G1 X50 Y90
G4 P0.5
(zigzag: 90 degree corners, incremental)
G91
G1 X10 Y-10 F3000
X10 Y10
X10 Y-10
X10 Y10
X10 Y-10
G90
G0 X0 Y0
M30
