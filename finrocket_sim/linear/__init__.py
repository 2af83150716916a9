"""The paper's linear state-space model and its analysis (margins, step response, Bode data)."""
