%
(offset-change.nc: one pocket cut twice, in G54 and then in G55, whose origins the program)
(sets with G10 L2. After the change the machine stands where it stood, its position named)
(anew: the rapid to the second pocket is the controller's G0, and the post predicts what it)
(leaves behind from the state the first pocket left, with the offsets the program sets)
G21 G90 G17 G94
G10 L2 P1 X0 Y0 Z0
G10 L2 P2 X40 Y5 Z0
G54
G0 X0 Y0 Z2
G1 Z-0.5 F300
G1 X20 F600
G1 Y10
G1 X0
G1 Y0
G0 Z2
G55
G0 X0 Y0
G1 Z-0.5 F300
G1 X20 F600
G1 Y10
G1 X0
G1 Y0
G0 Z2
M30
%
