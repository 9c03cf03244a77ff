<robot name="planar_2r">
  <!-- hand-written held-out arm for scripts/method_study.py: a planar 2R elbow (both axes z, links 0.3 m and 0.25 m along x) -->
  <link name="base"/><link name="upper"/><link name="fore"/><link name="tool"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3.0" upper="3.0" effort="10" velocity="3.0"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3.0" upper="3.0" effort="10" velocity="3.0"/></joint>
  <joint name="tool_fixed" type="fixed"><parent link="fore"/><child link="tool"/><origin xyz="0.25 0 0"/></joint>
</robot>
