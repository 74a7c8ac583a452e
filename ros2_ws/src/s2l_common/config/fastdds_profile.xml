<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The shake2learn Fast DDS participant profile (s2l_common/dds.py applies it to every s2l node
  and to the test harness, unless FASTRTPS_DEFAULT_PROFILES_FILE is set already).

  Fast DDS's default shared-memory segment is 512 KiB per participant. A 640x480 bgr8 camera
  image (921.6 kB) does not fit in it, so it went over UDP in 64 kB fragments instead: at 30 Hz a
  Python subscriber received 12-18 images/s (a lost fragment loses the image), and the reliable
  samples of the same participant (rig_sim's camera/markers and bending/raw) waited up to the
  writers' 3 s heartbeat for their repair. A 16 MiB segment holds about 17 such images in
  flight: images go through shared memory, whole (measured: bench/bench_camera.py).
  Same transports as Fast DDS's built-in default otherwise: shared memory on this host, UDPv4
  for discovery and other hosts.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>s2l_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>s2l_udpv4</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="s2l_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>s2l_shm</transport_id>
        <transport_id>s2l_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
