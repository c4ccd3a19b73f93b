<?xml version="1.0"?>
<!--
  One engine, two ACMs: the roll-front mount under /front and a rear mount under /rear, each
  with its own mount_sim, estimator and controller, on sim time; `record` writes both to one
  bag. engine_sim shakes both: the rear mount sits rear_lever_ratio times the front one's lever
  arm from the torque-roll axis (negative: the other side), so it moves that many times the
  front mount's displacement, and its estimator scales the gain map by the same ratio (a
  nominal geometry value from the drawings; both mounts are the same part). engine_sim waits
  for all seven participants and ends the launch. Then acm-report reads each mount from the
  bag (its namespace option: /front, then /rear).

    ros2 launch acm_bringup two_mounts.launch.xml bag:=out/two_mounts
-->
<launch>
  <arg name="bag" default="out/launch/two_mounts"
       description="bag folder to record both mounts into (must not exist)"/>
  <arg name="duration_s" default="20.0" description="[s] simulated time to run"/>
  <arg name="enable_at_s" default="3.0" description="[s] sim time at which both ACMs go on"/>
  <arg name="mode" default="flux"
       description="coil drive of both: flux (default), shaped (the paper's current shaping), naive, bias"/>
  <arg name="supply_voltage_v" default="13.5"
       description="[V] coil amplifier supply of both mounts and controllers"/>
  <arg name="rear_lever_ratio" default="-0.857"
       description="[1] rear mount's lever arm over the front one's (-0.30 m / 0.35 m)"/>

  <node pkg="acm_bag" exec="record" name="record" args="$(var bag) --all --sync"
        output="screen"/>

  <node pkg="acm_plant_sim" exec="mount_sim" name="mount_sim" namespace="/front" output="screen">
    <param from="$(find-pkg-share acm_plant_sim)/config/mount_sim.yaml"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
  </node>
  <node pkg="acm_estimator" exec="estimator" name="estimator" namespace="/front" output="screen">
    <param from="$(find-pkg-share acm_estimator)/config/estimator.yaml"/>
  </node>
  <node pkg="acm_controller" exec="controller" name="controller" namespace="/front"
        output="screen">
    <param from="$(find-pkg-share acm_controller)/config/controller.yaml"/>
    <param name="mode" value="$(var mode)"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="enable_at_s" value="$(var enable_at_s)"/>
  </node>

  <node pkg="acm_plant_sim" exec="mount_sim" name="mount_sim" namespace="/rear" output="screen">
    <param from="$(find-pkg-share acm_plant_sim)/config/mount_sim.yaml"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
  </node>
  <node pkg="acm_estimator" exec="estimator" name="estimator" namespace="/rear" output="screen">
    <param from="$(find-pkg-share acm_estimator)/config/estimator.yaml"/>
    <param name="gain_map_scale" value="$(var rear_lever_ratio)"/>
  </node>
  <node pkg="acm_controller" exec="controller" name="controller" namespace="/rear"
        output="screen">
    <param from="$(find-pkg-share acm_controller)/config/controller.yaml"/>
    <param name="mode" value="$(var mode)"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="enable_at_s" value="$(var enable_at_s)"/>
  </node>

  <node pkg="acm_plant_sim" exec="engine_sim" name="engine_sim" output="screen"
        on_exit="shutdown">
    <param from="$(find-pkg-share acm_plant_sim)/config/engine_sim.yaml"/>
    <param name="scenario" value="idle_d"/>
    <param name="duration_s" value="$(var duration_s)"/>
    <param name="mount_namespaces" value="['/front', '/rear']"/>
    <param name="mount_displacement_ratios" value="[1.0, $(var rear_lever_ratio)]"/>
    <param name="participants"
           value="['record', 'front/mount_sim', 'front/estimator', 'front/controller', 'rear/mount_sim', 'rear/estimator', 'rear/controller']"/>
  </node>
</launch>
