"""The manager's requests to its agents (flightlink/requests.py on `fleet/<vid>/agent`), wherever
they run: threads of the manager or processes of their own."""
from __future__ import annotations

from fleet.live.errors import FleetError
from flightlink import keys
from flightlink import requests as rq
from flightlink.wire import WireError, decode_json_object, encode_json


def call_each(session, reqs: dict, timeout: float = 5.0) -> dict:
    """{vid: request} sent at once, so the agents answer side by side; {vid: reply}, or FleetError
    naming the first that did not answer within timeout (or the request's REPLY_S, if longer)."""
    waits = {vid: max(timeout, getattr(req, "REPLY_S", 0.0)) for vid, req in reqs.items()}
    pending = {vid: session.get(keys.agent(vid), payload=encode_json(rq.agent_wire(req)), timeout=waits[vid])
               for vid, req in reqs.items()}
    out = {}
    for vid, replies in pending.items():
        refused = None
        for r in replies:
            if r.ok is not None and vid not in out:
                try:
                    out[vid] = decode_json_object(r.ok.payload.to_bytes())
                except WireError as exc:
                    refused = exc
        if vid not in out:
            if refused is not None:
                raise FleetError(f"{vid}: the agent's answer to {reqs[vid].OP!r} could not be read: {refused}")
            raise FleetError(f"{vid}: the agent did not answer {reqs[vid].OP!r} within {waits[vid]:.0f} s")
    return out
