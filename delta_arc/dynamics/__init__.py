"""How the robot moves: nominal models, the injected uncertainty and the plants (MuJoCo, ode)."""
