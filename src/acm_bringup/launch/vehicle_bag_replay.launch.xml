<?xml version="1.0"?>
<!--
  The paper's exciter test on a recorded vehicle: `replay` plays the bag's engine motion and
  pulses on sim time into mount_sim (which the recorded engine shakes), the estimator and the
  controller, which see only the pulses; `record` writes the run to out_bag. replay is the time
  source here and waits every block for the four nodes it names; when the bag ends it exits
  and the launch shuts the others down (record closes its bag). Then: acm-report OUT_BAG.

    ros2 launch acm_bringup vehicle_bag_replay.launch.xml bag:=bags/vehicle_idle_d
-->
<launch>
  <arg name="bag" description="the recorded vehicle bag (rosbag2 folder, MCAP storage)"/>
  <arg name="out_bag" default="out/launch/vehicle_bag_replay"
       description="bag folder to record the run into (must not exist)"/>
  <arg name="mode" default="flux"
       description="coil drive: flux (default), shaped (the paper's current shaping), naive, bias"/>
  <arg name="enable_at_s" default="2.0"
       description="[s] sim time at which the ACM goes on (-1: on from the start)"/>
  <arg name="supply_voltage_v" default="13.5"
       description="[V] coil amplifier supply, the same for the plant and the controller"/>

  <node pkg="acm_bag" exec="record" name="record" args="$(var out_bag) --all --sync"
        output="screen"/>
  <node pkg="acm_plant_sim" exec="mount_sim" name="mount_sim" output="screen">
    <param from="$(find-pkg-share acm_plant_sim)/config/mount_sim.yaml"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
  </node>
  <node pkg="acm_estimator" exec="estimator" name="estimator" output="screen">
    <param from="$(find-pkg-share acm_estimator)/config/estimator.yaml"/>
  </node>
  <node pkg="acm_controller" exec="controller" name="controller" output="screen">
    <param from="$(find-pkg-share acm_controller)/config/controller.yaml"/>
    <param name="mode" value="$(var mode)"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="enable_at_s" value="$(var enable_at_s)"/>
  </node>
  <node pkg="acm_bag" exec="replay" name="replay" output="screen" on_exit="shutdown"
        args="$(var bag) --participants record mount_sim estimator controller"/>
</launch>
