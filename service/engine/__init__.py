"""The physics engine: scenes, photosites, samplers, Poisson-disk patterns, filters, optics, shutters,
spectra, the imaging planner and the integrator.  Pure numerics: no I/O, no plotting, no HTTP."""
