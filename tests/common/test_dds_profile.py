"""The project's Fast DDS profile (s2l_common.dds): its shared-memory segment holds camera images,
it keeps Fast DDS's transports otherwise, and a profile the caller names is left alone."""
from __future__ import annotations

import xml.etree.ElementTree as ET

from s2l_common.dds import PROFILE_ENV, PROFILE_ENV_FASTDDS3, profile_path, use_project_profile

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
IMAGE_BYTES = 640 * 480 * 3   # the sim camera's bgr8 frame


def test_the_profile_is_the_default_participant_profile_with_a_segment_for_images():
    root = ET.parse(profile_path()).getroot()
    transports = {t.findtext("f:transport_id", namespaces=NS): t
                  for t in root.iterfind(".//f:transport_descriptor", NS)}
    kinds = {i: t.findtext("f:type", namespaces=NS) for i, t in transports.items()}
    assert sorted(kinds.values()) == ["SHM", "UDPv4"]   # Fast DDS's built-in pair, nothing else
    shm = next(t for t in transports.values() if t.findtext("f:type", namespaces=NS) == "SHM")
    # several whole images in flight, not one: a subscriber holds its buffers until it takes them
    assert int(shm.findtext("f:segment_size", namespaces=NS)) >= 8 * IMAGE_BYTES
    participant = root.find("f:participant", NS)
    assert participant.get("is_default_profile") == "true"
    used = [e.text for e in participant.iterfind(".//f:userTransports/f:transport_id", NS)]
    assert sorted(used) == sorted(transports)
    assert participant.findtext(".//f:useBuiltinTransports", namespaces=NS) == "false"


def test_use_project_profile_sets_it_unless_a_profile_is_named():
    env = {}
    assert use_project_profile(env) == str(profile_path()) == env[PROFILE_ENV]
    mine = {PROFILE_ENV: "/etc/my_fastdds.xml"}
    assert use_project_profile(mine) == "/etc/my_fastdds.xml" and mine == {PROFILE_ENV: "/etc/my_fastdds.xml"}
    mine3 = {PROFILE_ENV_FASTDDS3: "/etc/fastdds3.xml"}
    assert use_project_profile(mine3) == "/etc/fastdds3.xml" and PROFILE_ENV not in mine3
