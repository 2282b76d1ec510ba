"""Sensor models: imagers built on the engine's photosites and integrator.

- ccd — a CCD behind a colour filter array with the EMVA 1288 linear photon-to-DN chain.
- characterization — the EMVA 1288 measurement series simulated on a sensor, and its analysis.
- presets — documented sensor presets with their published sources.
- retina, retina_output — hexagonal cone mosaics of the human retina and their outputs.
- spec, spec_retina — request specifications.

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Curcio, C. A., Sloan, K. R., Kalina, R. E. & Hendrickson, A. E. (1990). Human photoreceptor topography.
*Journal of Comparative Neurology*, 292(4), 497–523. https://doi.org/10.1002/cne.902920402
"""

__all__: list[str] = []
