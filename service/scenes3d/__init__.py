"""3-D scenes: the bridge to Mitsuba 3 and the asset store scenes refer to.

One module per concern, importing only downwards (and never the application layer):

- :mod:`~service.scenes3d.config` — the layer's configuration
  (:class:`~service.scenes3d.config.Scene3DConfig`), handed over by the application from its settings;
  nothing here reads the environment;
- :mod:`~service.scenes3d.limits` — size and depth limits of a scene description;
- :mod:`~service.scenes3d.plugins` — the allowed Mitsuba plugins and the rules on names and strings;
- :mod:`~service.scenes3d.transforms` — canonical transforms as 4 × 4 matrices (Mitsuba's conventions);
- :mod:`~service.scenes3d.assets` — uploaded and built-in files a scene may name;
- :mod:`~service.scenes3d.checking` — checking a description before Mitsuba sees it;
- :mod:`~service.scenes3d.xml_scene` — hardened Mitsuba XML → the dictionary form;
- :mod:`~service.scenes3d.builtin_scenes` — the built-in scenes;
- :mod:`~service.scenes3d.renderer` — which Mitsuba variant runs, and the lock around Mitsuba;
- :mod:`~service.scenes3d.loading` — loading, caching and tracing rays through a scene;
- :mod:`~service.scenes3d.ray_scene` — the scene the imaging path samples along rays.

Mitsuba 3: Jakob, W. et al. (2022), *Mitsuba 3 renderer*, https://mitsuba-renderer.org.
"""
