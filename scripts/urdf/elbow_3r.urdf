<robot name="elbow_3r">
  <!-- hand-written held-out arm for scripts/method_study.py: a 3R elbow arm (yaw about z, two pitches about y; links 0.4 m and 0.35 m) -->
  <link name="base"/><link name="turret"/><link name="upper"/><link name="fore"/><link name="tool"/>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="turret"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3.0" upper="3.0" effort="10" velocity="2.5"/></joint>
  <joint name="shoulder" type="revolute"><parent link="turret"/><child link="upper"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="10" velocity="2.5"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="2.8" effort="10" velocity="2.5"/></joint>
  <joint name="tool_fixed" type="fixed"><parent link="fore"/><child link="tool"/><origin xyz="0.35 0 0"/></joint>
</robot>
