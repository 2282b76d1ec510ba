"""The physics engine: scenes, photosites, samplers, Poisson-disk patterns, filters, optics, shutters,
spectra, the imaging planner and the integrator.  Pure numerics: no I/O, no plotting, no HTTP.

The engine evaluates the imager integral R = ∫T ∫Ω ∫A ∫λ L·P·S·Q·cos θ of the EMVA 1288 linear camera
model by randomised quasi-Monte Carlo with per-photosite standard errors, with closed forms where they
exist; each module names the standard or paper it implements.

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Pharr, M., Jakob, W. & Humphreys, G. (2016). *Physically Based Rendering: From Theory to Implementation*,
3rd ed. Morgan Kaufmann. https://pbr-book.org/

Owen, A. B. (1997). Scrambled net variance for integrals of smooth functions. *The Annals of Statistics*,
25(4), 1541–1562. https://doi.org/10.1214/aos/1031594731
"""

__all__: list[str] = []
