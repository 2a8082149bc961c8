"""Drawing: the scene's instance rows, the GL renderer and its shaders, partial redraws,
the offscreen renderer and PNG files."""
