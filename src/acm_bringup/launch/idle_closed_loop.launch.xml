<?xml version="1.0"?>
<!--
  The paper's Section 6 test on sim time (what `make demo` runs): engine_sim at 750 rev/min
  idle in D shakes mount_sim; the ACM is off until enable_at_s, then on; `record` writes every
  topic to a bag (rosbag2 layout, MCAP storage). engine_sim is the time source and waits, every
  10 ms block, for the four participants named below, so the start order does not matter; when
  it has simulated duration_s it exits and the launch shuts the others down (record closes its
  bag). Then: acm-report BAG.

    ros2 launch acm_bringup idle_closed_loop.launch.xml bag:=out/idle mode:=shaped
-->
<launch>
  <arg name="bag" default="out/launch/idle_closed_loop"
       description="bag folder to record into (must not exist)"/>
  <arg name="duration_s" default="20.0" description="[s] simulated time to run"/>
  <arg name="enable_at_s" default="3.0" description="[s] sim time at which the ACM goes on"/>
  <arg name="mode" default="flux"
       description="coil drive: flux (default), shaped (the paper's current shaping), naive, bias"/>
  <arg name="supply_voltage_v" default="13.5"
       description="[V] coil amplifier supply, the same for the plant and the controller"/>
  <arg name="unit_seed" default="-1"
       description="simulated mount: -1 the ideal datasheet unit, else a drawn real unit"/>
  <arg name="ambient_temperature_c" default="23.0" description="[degC] the drawn unit's ambient"/>
  <arg name="calibration_file" default=""
       description="the unit's end-of-line record (acm-eol); empty: the nominal model"/>

  <node pkg="acm_bag" exec="record" name="record" args="$(var bag) --all --sync"
        output="screen"/>
  <node pkg="acm_plant_sim" exec="mount_sim" name="mount_sim" output="screen">
    <param from="$(find-pkg-share acm_plant_sim)/config/mount_sim.yaml"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="unit_seed" value="$(var unit_seed)"/>
    <param name="ambient_temperature_c" value="$(var ambient_temperature_c)"/>
  </node>
  <node pkg="acm_estimator" exec="estimator" name="estimator" output="screen">
    <param from="$(find-pkg-share acm_estimator)/config/estimator.yaml"/>
  </node>
  <node pkg="acm_controller" exec="controller" name="controller" output="screen">
    <param from="$(find-pkg-share acm_controller)/config/controller.yaml"/>
    <param name="mode" value="$(var mode)"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="calibration_file" value="$(var calibration_file)"/>
    <param name="enable_at_s" value="$(var enable_at_s)"/>
  </node>
  <node pkg="acm_plant_sim" exec="engine_sim" name="engine_sim" output="screen"
        on_exit="shutdown">
    <param from="$(find-pkg-share acm_plant_sim)/config/engine_sim.yaml"/>
    <param name="scenario" value="idle_d"/>
    <param name="duration_s" value="$(var duration_s)"/>
    <param name="participants" value="['record', 'mount_sim', 'estimator', 'controller']"/>
  </node>
</launch>
