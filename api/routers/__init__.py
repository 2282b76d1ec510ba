"""The routers, one module per group of endpoints.  Each route is thin:

1. **parse** — FastAPI validates the body against a request spec of :mod:`service.app.requests` (or
   :mod:`sensor_models.spec`) and the query parameters; a route only reads what FastAPI cannot
   (e.g. a filter's parameters as free query parameters);
2. **call one plain function of** :mod:`service.app` — it knows nothing of HTTP, takes the spec and the
   limits, and returns a typed result (:mod:`service.app.results`); the work runs inside
   ``app.state.slots``, which bounds the simulations that run at once;
3. **encode** — the result's own encoder (``to_json``, ``to_png``, ``to_exr``) gives the bytes, which go
   out unchanged in a :class:`fastapi.Response` (:func:`api.responses.json_response`,
   :func:`api.responses.media_response`).

Convention for the documented schema: no route declares ``response_model`` (FastAPI would validate and
re-serialise every response, large arrays included, and the bytes are the encoder's, not FastAPI's).
Every route declares its 200 body in ``responses=`` instead, with :func:`api.responses.documented`: the
JSON schema model of :mod:`api.schemas`, :mod:`api.schemas_sampling` or :mod:`api.schemas_sensors`, the
other media types the route returns (``image/png``, ``image/x-exr``), and its error responses
(:func:`api.responses.error_responses`; :class:`api.schemas.ErrorResponse` bodies written by
:mod:`api.errors`).  An application-layer error becomes an HTTP status only here or in :mod:`api.errors`.
"""
