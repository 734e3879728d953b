"""eatrun: experiment runner for tracking-rate regulation (error adaptive tracking).

Reproduces and extends Diaz-del-Rio et al., "Improving Tracking of Trajectories through
Tracking Rate Regulation: Application to UAVs", Sensors 2022, 22, 9795.
"""

__version__ = "0.1.0"
