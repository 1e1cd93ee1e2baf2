<?xml version="1.0"?>
<!-- LEAP hand (right), authored from published numbers; see scripts/make_builtin_hands.py -->
<robot name="leap">
  <link name="wrist">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <link name="palm_lower">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.237"/><inertia ixx="2.37e-05" ixy="0" ixz="0" iyy="2.37e-05" iyz="0" izz="2.37e-05"/></inertial>
    <collision><origin xyz="-0.009 0.008 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></collision>
    <collision><origin xyz="-0.009 -0.037 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></collision>
    <collision><origin xyz="-0.009 -0.082 -0.011" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.034"/></geometry></collision>
    <collision><origin xyz="-0.066 -0.078 -0.0115" rpy="0 0 -0.2967"/><geometry><box size="0.058 0.02 0.046"/></geometry></collision>
    <collision><origin xyz="-0.03 -0.035 -0.003" rpy="0 0 0"/><geometry><box size="0.02 0.12 0.03"/></geometry></collision>
    <collision><origin xyz="-0.032 -0.035 -0.024" rpy="0 0.785 0"/><geometry><box size="0.01 0.12 0.02"/></geometry></collision>
    <collision><origin xyz="-0.048 -0.033 -0.0115" rpy="0 0 0"/><geometry><box size="0.024 0.116 0.046"/></geometry></collision>
    <collision><origin xyz="-0.078 -0.053 -0.0115" rpy="0 0 0"/><geometry><box size="0.044 0.052 0.046"/></geometry></collision>
    <collision><origin xyz="-0.098 -0.009 -0.006" rpy="0 0 0"/><geometry><box size="0.004 0.036 0.034"/></geometry></collision>
    <collision><origin xyz="-0.078 -0.003 0.01" rpy="0 0 0"/><geometry><box size="0.044 0.056 0.004"/></geometry></collision>
  </link>
  <link name="mcp_joint">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.044"/><inertia ixx="4.4e-06" ixy="0" ixz="0" iyy="4.4e-06" iyz="0" izz="4.4e-06"/></inertial>
    <collision><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></collision>
    <collision><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></collision>
    <collision><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></collision>
    <collision><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></collision>
  </link>
  <link name="pip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.2e-06" ixy="0" ixz="0" iyy="3.2e-06" iyz="0" izz="3.2e-06"/></inertial>
    <collision><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <link name="dip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.037"/><inertia ixx="3.7e-06" ixy="0" ixz="0" iyy="3.7e-06" iyz="0" izz="3.7e-06"/></inertial>
    <collision><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></collision>
    <collision><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></collision>
    <collision><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></collision>
  </link>
  <link name="fingertip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.016"/><inertia ixx="1.6e-06" ixy="0" ixz="0" iyy="1.6e-06" iyz="0" izz="1.6e-06"/></inertial>
    <collision><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></collision>
    <collision><origin xyz="-0.0008 -0.0348 0.0145" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.011" length="0.0086"/></geometry></collision>
  </link>
  <link name="mcp_joint_2">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.044"/><inertia ixx="4.4e-06" ixy="0" ixz="0" iyy="4.4e-06" iyz="0" izz="4.4e-06"/></inertial>
    <collision><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></collision>
    <collision><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></collision>
    <collision><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></collision>
    <collision><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></collision>
  </link>
  <link name="pip_2">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.2e-06" ixy="0" ixz="0" iyy="3.2e-06" iyz="0" izz="3.2e-06"/></inertial>
    <collision><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <link name="dip_2">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.037"/><inertia ixx="3.7e-06" ixy="0" ixz="0" iyy="3.7e-06" iyz="0" izz="3.7e-06"/></inertial>
    <collision><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></collision>
    <collision><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></collision>
    <collision><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></collision>
  </link>
  <link name="fingertip_2">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.016"/><inertia ixx="1.6e-06" ixy="0" ixz="0" iyy="1.6e-06" iyz="0" izz="1.6e-06"/></inertial>
    <collision><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></collision>
    <collision><origin xyz="-0.0008 -0.0348 0.0145" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.011" length="0.0086"/></geometry></collision>
  </link>
  <link name="mcp_joint_3">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.044"/><inertia ixx="4.4e-06" ixy="0" ixz="0" iyy="4.4e-06" iyz="0" izz="4.4e-06"/></inertial>
    <collision><origin xyz="-0.027 0.042 0.015" rpy="0 0 0"/><geometry><box size="0.028 0.04 0.02"/></geometry></collision>
    <collision><origin xyz="0 0.018 0.0147" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.034"/></geometry></collision>
    <collision><origin xyz="-0.0262 0.02 0.0146" rpy="0 0 0"/><geometry><box size="0.034 0.006 0.02"/></geometry></collision>
    <collision><origin xyz="-0.0295 0.035 0.029" rpy="0 0 0"/><geometry><box size="0.02 0.024 0.008"/></geometry></collision>
  </link>
  <link name="pip_3">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.2e-06" ixy="0" ixz="0" iyy="3.2e-06" iyz="0" izz="3.2e-06"/></inertial>
    <collision><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <link name="dip_3">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.037"/><inertia ixx="3.7e-06" ixy="0" ixz="0" iyy="3.7e-06" iyz="0" izz="3.7e-06"/></inertial>
    <collision><origin xyz="0.0075 -0.035 0.015" rpy="0 0 0"/><geometry><box size="0.034 0.022 0.026"/></geometry></collision>
    <collision><origin xyz="0 -0.016 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.034"/></geometry></collision>
    <collision><origin xyz="0 -0.02 0.015" rpy="0 0 0"/><geometry><box size="0.016 0.006 0.026"/></geometry></collision>
  </link>
  <link name="fingertip_3">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.016"/><inertia ixx="1.6e-06" ixy="0" ixz="0" iyy="1.6e-06" iyz="0" izz="1.6e-06"/></inertial>
    <collision><origin xyz="0 -0.017 0.015" rpy="0 0 0"/><geometry><box size="0.02 0.006 0.03"/></geometry></collision>
    <collision><origin xyz="-0.0008 -0.0348 0.0145" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.011" length="0.0086"/></geometry></collision>
  </link>
  <link name="pip_4">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.032"/><inertia ixx="3.2e-06" ixy="0" ixz="0" iyy="3.2e-06" iyz="0" izz="3.2e-06"/></inertial>
    <collision><origin xyz="0.0075 -0.0002 -0.011" rpy="0 0 0"/><geometry><box size="0.034 0.026 0.022"/></geometry></collision>
  </link>
  <link name="thumb_pip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.003"/><inertia ixx="3e-07" ixy="0" ixz="0" iyy="3e-07" iyz="0" izz="3e-07"/></inertial>
    <collision><origin xyz="0 0 -0.0015" rpy="0 0 0"/><geometry><box size="0.018 0.033 0.004"/></geometry></collision>
    <collision><origin xyz="0 -0.015 -0.013" rpy="0 0 0"/><geometry><box size="0.014 0.004 0.02"/></geometry></collision>
    <collision><origin xyz="0 0.015 -0.013" rpy="0 0 0"/><geometry><box size="0.014 0.004 0.02"/></geometry></collision>
  </link>
  <link name="thumb_dip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.038"/><inertia ixx="3.8e-06" ixy="0" ixz="0" iyy="3.8e-06" iyz="0" izz="3.8e-06"/></inertial>
    <collision><origin xyz="0 0.0105 -0.014" rpy="0 0 0"/><geometry><box size="0.02 0.04 0.024"/></geometry></collision>
    <collision><origin xyz="0 0.031 -0.015" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.032"/></geometry></collision>
    <collision><origin xyz="-0.0135 0.0175 -0.011656" rpy="0 0 0"/><geometry><box size="0.01 0.024 0.018"/></geometry></collision>
  </link>
  <link name="thumb_fingertip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.049"/><inertia ixx="4.9e-06" ixy="0" ixz="0" iyy="4.9e-06" iyz="0" izz="4.9e-06"/></inertial>
    <collision><origin xyz="0 -0.0085 -0.015" rpy="0 0 0"/><geometry><box size="0.02 0.036 0.024"/></geometry></collision>
    <collision><origin xyz="0 -0.029 -0.014" rpy="0 0 0"/><geometry><box size="0.02 0.004 0.03"/></geometry></collision>
    <collision><origin xyz="0.015 -0.0175 -0.0115" rpy="0 0 0"/><geometry><box size="0.008 0.024 0.018"/></geometry></collision>
    <collision><origin xyz="-0.0008 -0.0458 -0.0145" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.011" length="0.0106"/></geometry></collision>
  </link>
  <joint name="palm_mount" type="fixed">
    <origin xyz="0 0.038 0.098" rpy="0 -1.570796327 0"/>
    <parent link="wrist"/>
    <child link="palm_lower"/>
  </joint>
  <joint name="1" type="revolute">
    <origin xyz="-0.0070952497 0.0230577561 -0.0187224036" rpy="1.570796327 1.570796327 0"/>
    <parent link="palm_lower"/>
    <child link="mcp_joint"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.314" upper="2.23" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="0" type="revolute">
    <origin xyz="-0.0122 0.0381 0.0145" rpy="-1.570796327 0 1.570796327"/>
    <parent link="mcp_joint"/>
    <child link="pip"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.047" upper="1.047" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="2" type="revolute">
    <origin xyz="0.015 0.0143 -0.013" rpy="1.570796327 -1.570796327 0"/>
    <parent link="pip"/>
    <child link="dip"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.506" upper="1.885" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="3" type="revolute">
    <origin xyz="0 -0.0361 0.0002" rpy="0 0 0"/>
    <parent link="dip"/>
    <child link="fingertip"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.366" upper="2.042" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="5" type="revolute">
    <origin xyz="-0.0070952497 -0.0223922439 -0.0187224036" rpy="1.570796327 1.570796327 0"/>
    <parent link="palm_lower"/>
    <child link="mcp_joint_2"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.314" upper="2.23" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="4" type="revolute">
    <origin xyz="-0.0122 0.0381 0.0145" rpy="-1.570796327 0 1.570796327"/>
    <parent link="mcp_joint_2"/>
    <child link="pip_2"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.047" upper="1.047" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="6" type="revolute">
    <origin xyz="0.015 0.0143 -0.013" rpy="1.570796327 -1.570796327 0"/>
    <parent link="pip_2"/>
    <child link="dip_2"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.506" upper="1.885" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="7" type="revolute">
    <origin xyz="0 -0.0361 0.0002" rpy="0 0 0"/>
    <parent link="dip_2"/>
    <child link="fingertip_2"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.366" upper="2.042" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="9" type="revolute">
    <origin xyz="-0.0070952454 -0.0678422439 -0.0187224077" rpy="1.570796327 1.570796327 0"/>
    <parent link="palm_lower"/>
    <child link="mcp_joint_3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.314" upper="2.23" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="8" type="revolute">
    <origin xyz="-0.0122 0.0381 0.0145" rpy="-1.570796327 0 1.570796327"/>
    <parent link="mcp_joint_3"/>
    <child link="pip_3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.047" upper="1.047" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="10" type="revolute">
    <origin xyz="0.015 0.0143 -0.013" rpy="1.570796327 -1.570796327 0"/>
    <parent link="pip_3"/>
    <child link="dip_3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.506" upper="1.885" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="11" type="revolute">
    <origin xyz="0 -0.0361 0.0002" rpy="0 0 0"/>
    <parent link="dip_3"/>
    <child link="fingertip_3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.366" upper="2.042" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="12" type="revolute">
    <origin xyz="-0.0693952497 -0.0012422439 -0.0216224036" rpy="0 1.570796327 0"/>
    <parent link="palm_lower"/>
    <child link="pip_4"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.349" upper="2.094" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="13" type="revolute">
    <origin xyz="0 0.0143 -0.013" rpy="1.570796327 -1.570796327 0"/>
    <parent link="pip_4"/>
    <child link="thumb_pip"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.47" upper="2.443" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="14" type="revolute">
    <origin xyz="0 0.0145 -0.017" rpy="-1.570796327 0 0"/>
    <parent link="thumb_pip"/>
    <child link="thumb_dip"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.2" upper="1.9" effort="0.95" velocity="3.14"/>
  </joint>
  <joint name="15" type="revolute">
    <origin xyz="0 0.0466 0.0002" rpy="0 0 3.141592654"/>
    <parent link="thumb_dip"/>
    <child link="thumb_fingertip"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.34" upper="1.88" effort="0.95" velocity="3.14"/>
  </joint>
</robot>
