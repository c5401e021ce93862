"""State estimation between the plant's measurements and the control law."""
