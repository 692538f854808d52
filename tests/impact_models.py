"""Small arms shared by the impact tests: a 1-DOF series-elastic joint (link of mass MASS whose
centre of mass and end effector are R from a vertical axis; gravity along the axis)."""

MASS, R, IC = 2.0, 0.3, 0.004

ONE_JOINT_URDF = f"""<?xml version="1.0"?>
<robot name="one_joint">
  <link name="base"/>
  <link name="link"><inertial><origin xyz="{R} 0 0"/><mass value="{MASS}"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="{IC}" iyz="0" izz="{IC}"/></inertial></link>
  <link name="tip"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="link"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="55" velocity="10"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="link"/><child link="tip"/><origin xyz="{R} 0 0"/></joint>
</robot>
"""
