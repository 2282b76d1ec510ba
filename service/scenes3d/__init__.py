"""3-D scenes: the bridge to Mitsuba 3 (hardened scene descriptions, built-in scenes, the renderer,
the ray scene the imaging path samples) and the asset store scenes refer to."""
