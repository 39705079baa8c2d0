; expect: 6:1: error: parameters ('#') are not supported
; expect: 7:5: error: expressions ('[...]') are not supported
; expect: 8:1: error: O-words (subroutines and control flow) are not supported
; expect: 9:6: error: function sin[...] is not supported
G21 G90
#1 = 5
G0 X[#1 * 2] Y0
O100 sub
G0 X sin[30]
M30
