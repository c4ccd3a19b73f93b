<?xml version="1.0"?>
<!--
  The ACM's nodes for a standard bag player (ros2 bag play with its clock on): mount_sim, the
  estimator and the controller without the block protocol (sync_blocks false: each works on its
  input data as it arrives, nobody waits for anybody) and on the player's time (use_sim_time,
  from its /clock); `record` writes every topic to out_bag. Start this, then the player, which
  publishes only the bag's data and /clock:

    ros2 launch acm_bringup bag_play_graph.launch.xml
    ros2 bag play bags/vehicle_idle_d, options clock 40 and delay 2 (two dashes each)

  No node exits at the bag's end: stop the launch with Ctrl-C (record closes its bag), and
  start it again before another bag. Against vehicle_bag_replay.launch.xml (the project's
  replay as the sim-time source) runs are no longer bit-identical: a command that comes late
  on a loaded machine costs cancellation (acm-bench realtime measures the latency).
-->
<launch>
  <arg name="out_bag" default="out/launch/bag_play_graph"
       description="bag folder to record the run into (must not exist)"/>
  <arg name="mode" default="flux"
       description="coil drive: flux (default), shaped (the paper's current shaping), naive, bias"/>
  <arg name="enable_at_s" default="2.0"
       description="[s] bag time at which the ACM goes on (-1: on from the start)"/>
  <arg name="supply_voltage_v" default="13.5"
       description="[V] coil amplifier supply, the same for the plant and the controller"/>

  <node pkg="acm_bag" exec="record" name="record" args="$(var out_bag) --all" output="screen"/>
  <node pkg="acm_plant_sim" exec="mount_sim" name="mount_sim" output="screen">
    <param from="$(find-pkg-share acm_plant_sim)/config/mount_sim.yaml"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="sync_blocks" value="false"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="acm_estimator" exec="estimator" name="estimator" output="screen">
    <param from="$(find-pkg-share acm_estimator)/config/estimator.yaml"/>
    <param name="sync_blocks" value="false"/>
    <param name="use_sim_time" value="true"/>
  </node>
  <node pkg="acm_controller" exec="controller" name="controller" output="screen">
    <param from="$(find-pkg-share acm_controller)/config/controller.yaml"/>
    <param name="mode" value="$(var mode)"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="enable_at_s" value="$(var enable_at_s)"/>
    <param name="sync_blocks" value="false"/>
    <param name="use_sim_time" value="true"/>
  </node>
</launch>
