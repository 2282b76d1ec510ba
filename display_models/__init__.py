"""Display models: continuous light sources reconstructed from discrete pixel values.

- sample_and_hold — the zero-order hold: a DAC's held signal (1-D) and an LCD's box pixels held per frame.
- crt — Gaussian phosphor spots behind a shadow mask or aperture grille, raster-scanned, decaying phosphors.
- subpixel — RGB/BGR stripe, delta and PenTile RGBG panels of subpixel boxes.
- ideal — an ideal display reconstructing with any filter of service.engine.filters.
- colour_model — EOTFs (sRGB, gamma, BT.1886, PQ), spectral primaries, ambient reflection, XYZ.
- emission — a display's emitted spectral radiance as a service.engine.scenes.Scene (what sensors photograph).
- spec, build, outputs — request specifications, their construction, and a displayed image's outputs.

References
----------
Farrell, J. E., Ng, G., Ding, X., Larson, K. & Wandell, B. A. (2008). A display simulation toolbox for
image quality evaluation. *Journal of Display Technology*, 4(2), 262–270.
https://doi.org/10.1109/JDT.2008.918819

IEC (1999). IEC 61966-2-1:1999, Multimedia systems and equipment — Colour measurement and management —
Part 2-1: Colour management — Default RGB colour space — sRGB. International Electrotechnical Commission.
"""

__all__: list[str] = []
