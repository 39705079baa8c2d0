(between-moves.nc: what CAM posts and laser programs write between feed moves)
(a repeated point, F and S words, a plane code, N-only lines, synchronised outputs,)
(and an M-code mid-path: only the dense blocks, their S and comments stay inside a section)
G21 G90 G17 G94
G0 X0 Y0 Z1
M3 S8000
G1 Z0 F1200
N100 G1 X10 Y0 F3000
G1 X10 Y0 (a CAM's repeated point)
N110
F2400
G17
X10 Y10 S9000
G1 X10 Y10 F2400 (the point again, with the feed in force)
M62 P0 (laser gate on with the next move)
X0 Y10
M63 P0
S8500
X0 Y0
M8 (coolant on: the machine stops here)
X5 Y5
G0 Z5
M5 M9
M30
