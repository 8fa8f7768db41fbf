"""Pictures of results: the paper's figures (matplotlib) and offscreen videos (MuJoCo, EGL)."""
