<?xml version='1.0' encoding='UTF-8'?>
<!--
  PlotJuggler layout for the ACM graph (File > Load layout, then load the bag's .mcap or start
  the ROS 2 topic subscriber). PlotJuggler plots scalar fields against time; the graph's 20 kHz
  signals are 200-sample arrays per 10 ms block, which it splits into one series per index, so
  the waveforms are in the Foxglove layout (acm_graph.foxglove.json, its index plots) and here
  are the per-block scalars: the estimated firing order, the intended actuator force, the
  crank speed and the estimate's quality.
-->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="ACM" containers="1">
   <Container>
    <DockSplitter orientation="-" count="3" sizes="0.34;0.33;0.33">
     <DockArea name="firing order [N]: estimated chassis force, intended actuator force">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/acm/harmonic/amplitude_n[0]" color="#1f77b4"/>
       <curve name="/acm/coil_command/force_amplitude_n" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="crank speed [rev/min]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/acm/harmonic/engine_speed_rpm" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="estimate quality [1]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/acm/harmonic/quality[0]" color="#9467bd"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <previouslyLoaded_Datafiles/>
 <customMathEquations/>
 <snippets/>
</root>
