"""Display models: continuous light sources reconstructed from discrete pixel values.

- sample_and_hold — the zero-order hold: a DAC's held signal (1-D) and an LCD's box pixels held per frame.
- crt — Gaussian phosphor spots behind a shadow mask or aperture grille, raster-scanned, decaying phosphors.
- subpixel — RGB/BGR stripe, delta and PenTile RGBG panels of subpixel boxes.
- ideal — an ideal display reconstructing with any filter of service.engine.filters.
- colour_model — EOTFs (sRGB, gamma, BT.1886, PQ), spectral primaries, ambient reflection, XYZ.
- emission — a display's emitted spectral radiance as a service.engine.scenes.Scene (what sensors photograph).
- spec, build — request specifications and their construction.
"""
