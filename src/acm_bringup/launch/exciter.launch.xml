<?xml version="1.0"?>
<!--
  The paper's dynamic-stiffness test (Fig. 17) on sim time: exciter_sim moves the engine side
  of mount_sim (its chassis fixed, /lab/transmitted_force the rig's force transducer) in a
  stepped sine, the frequencies of exciter_sim.yaml (20 to 100 Hz) dwell_s each, twice: the
  ACM off in the first sweep and on in the second, from enable_at_s, which must be the first
  sweep's length (9 frequencies x dwell_s; exciter_sim's log gives it). In place of the
  estimator the rig gives the controller its reference on acm/harmonic: the passive force of
  the displacement on the datasheet mount. exciter_sim is the time source and ends the
  launch. Then acm-report BAG, with the switch-on at ENABLE_AT_S, gives the dynamic stiffness
  off and on at each frequency (summary.md, frf.csv, frf.png); the exciter scenario of
  acm-demo runs both.

    ros2 launch acm_bringup exciter.launch.xml bag:=out/exciter
-->
<launch>
  <arg name="bag" default="out/launch/exciter"
       description="bag folder to record into (must not exist)"/>
  <arg name="amplitude_m" default="0.0001"
       description="[m] engine-side displacement amplitude (the paper: 0.1 mm)"/>
  <arg name="dwell_s" default="1.5" description="[s] time at each frequency"/>
  <arg name="enable_at_s" default="13.5"
       description="[s] the ACM goes on: the first sweep's length, 9 x dwell_s"/>
  <arg name="mode" default="flux"
       description="coil drive: flux (default), shaped (the paper's current shaping), naive, bias"/>
  <arg name="supply_voltage_v" default="13.5"
       description="[V] coil amplifier supply, the same for the plant and the controller"/>

  <node pkg="acm_bag" exec="record" name="record" args="$(var bag) --all --sync"
        output="screen"/>
  <node pkg="acm_plant_sim" exec="mount_sim" name="mount_sim" output="screen">
    <param from="$(find-pkg-share acm_plant_sim)/config/mount_sim.yaml"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
  </node>
  <node pkg="acm_controller" exec="controller" name="controller" output="screen">
    <param from="$(find-pkg-share acm_controller)/config/controller.yaml"/>
    <param name="mode" value="$(var mode)"/>
    <param name="supply_voltage_v" value="$(var supply_voltage_v)"/>
    <param name="enable_at_s" value="$(var enable_at_s)"/>
  </node>
  <node pkg="acm_plant_sim" exec="exciter_sim" name="exciter_sim" output="screen"
        on_exit="shutdown">
    <param from="$(find-pkg-share acm_plant_sim)/config/exciter_sim.yaml"/>
    <param name="amplitude_m" value="$(var amplitude_m)"/>
    <param name="dwell_s" value="$(var dwell_s)"/>
    <param name="participants" value="['record', 'mount_sim', 'controller']"/>
  </node>
</launch>
