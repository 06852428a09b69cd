"""PX4 SITL's link ports for instance I (flightlink/ports.py), worked by hand from px4-rc.mavlink:
GCS 18570+I -> 14550, API 14580+I -> 14540+I, payload 14280+I -> 14030+I."""
from flightlink.ports import AGENT_LINKS, agent_call_port, agent_link, link_ports


def test_instance_0_and_3_ports():
    assert link_ports(0) == {"gcs_local": 18570, "gcs_remote": 14550, "api_local": 14580, "api_remote": 14540,
                             "payload_local": 14280, "payload_remote": 14030}
    p = link_ports(3, gcs_remote=25003)
    assert p == {"gcs_local": 18573, "gcs_remote": 25003, "api_local": 14583, "api_remote": 14543,
                 "payload_local": 14283, "payload_remote": 14033}


def test_the_payload_ports_are_no_other_link_port_of_any_instance_in_range():
    """GIVEN instances 0..249 WHEN their ports are listed THEN no payload port (local or remote) of
    one is any port of another, or of itself on another link (from 250 on, 14030+I = 14280+(I-250))."""
    ports = [link_ports(i) for i in range(250)]
    payload = [(i, p[k]) for i, p in enumerate(ports) for k in ("payload_local", "payload_remote")]
    assert len({port for _, port in payload}) == len(payload)
    others = {p[k] for p in ports for k in ("gcs_local", "gcs_remote", "api_local", "api_remote")}
    assert not others & {port for _, port in payload}
    assert link_ports(250)["payload_remote"] == link_ports(0)["payload_local"]


def test_agents_call_where_pxs_remote_ports_run_into_local_ones():
    """GIVEN an agent listening where a link sends (14540+I API, 14030+I payload)
    WHEN that port is another instance's own port of the link (API from I = 40: 14540+40 = 14580;
    payload from I = 250: 14030+250 = 14280)
    THEN it calls the vehicle's own port of that link instead; below, and on any other base, it listens."""
    assert agent_call_port(14030, 0) is None and agent_call_port(14030, 249) is None
    assert agent_call_port(14030, 250) == 14280 + 250 and agent_call_port(14030, 253) == 14533
    assert agent_call_port(14540, 39) is None and agent_call_port(14540, 40) == 14620
    assert agent_call_port(14540, 3) is None
    assert agent_call_port(29000, 253) is None and agent_call_port(14280, 253) is None


def test_the_agent_link_follows_the_port_base():
    """The payload link on 14030+I; the API link on 14540+I and behind a proxy on any other base."""
    assert agent_link(14030) == "payload" == AGENT_LINKS[0]
    assert agent_link(14540) == "api" and agent_link(29000) == "api"
    assert set(AGENT_LINKS) == {"payload", "api", "px4-zenoh"}
