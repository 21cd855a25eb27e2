"""Safety controllers: CBF-QP on the virtual leading point, go-to-goal nominal, MPC-DCBF."""
