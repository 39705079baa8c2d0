; expect: 7:8: error: division by zero
; expect: 8:5: error: named parameter #<depth> is not defined
; expect: 9:1: error: o200 call: no subroutine o200 is defined
G21 G90
#1 = 5
G0 X[#1 * 2] Y0
G0 X[1 / 0]
G0 Z#<depth>
O200 call
M30
