"""A local web page for riders: upload a course, get the plan (``pacing serve``).

Needs the ``web`` extra (``pip install 'pacing[web]'``: FastAPI, uvicorn,
python-multipart, Jinja2, plotly).  `pacing.web.app.create_app` builds the
app, `pacing.web.app.serve` runs it; the solves run in
`pacing.web.jobs.SolvePool`.
"""
