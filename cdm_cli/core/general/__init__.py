"""Any SISO or SIMO loop: the Diophantine solve, given controllers, several outputs, parametric plants,
stability ranges."""
