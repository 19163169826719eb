"""The operator's console: a web page, HTTP endpoints (the SPARQL 1.1 Protocol, tasks, plans,
robots, places, live events) and a live Foxglove server, all on the bus like any other client.

Pure parts: `core` (access, errors, request parsing, JSON), `live` (what the bus says now, and the
fan-out to the page), `sitemap` (the explicit model as JSON, the selectable lists), `sparql`
(content negotiation, TSV). `web` is the Starlette app over a `ConsoleBus`; `adapter` is the only
module that knows Zenoh; `foxglove_live` publishes the same `/viz/*` channels as the recordings.
"""
