"""Four-magnet lever studies (thesis chapters 5-6).

Speed sweeps, kappa calibration, Design 2 lever scan and a nonlinear run.
"""
