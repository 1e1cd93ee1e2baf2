<?xml version="1.0"?>
<!-- DLR/HIT Hand II (right), authored from published numbers; see scripts/make_builtin_hands.py -->
<robot name="dlr_hit2">
  <link name="palm">
    <inertial><origin xyz="0.0112 0 0.0566" rpy="0 0 0"/><mass value="1.1485"/><inertia ixx="2.2458e-3" ixy="-2.7421e-4" ixz="0" iyy="2.2203e-3" iyz="0" izz="1.9003e-3"/></inertial>
    <collision><origin xyz="0.001 0.0015 0.0515" rpy="0 0 0"/><geometry><box size="0.07 0.127 0.107"/></geometry></collision>
    <collision><origin xyz="0.055 0.035 0.06" rpy="0 0 0"/><geometry><box size="0.04 0.05 0.07"/></geometry></collision>
  </link>
  <link name="thumb_base">
    <inertial><origin xyz="0.02749 0 0" rpy="0 0 0"/><mass value="0.0176"/><inertia ixx="1.76e-06" ixy="0" ixz="0" iyy="1.76e-06" iyz="0" izz="1.76e-06"/></inertial>
  </link>
  <link name="thumb_proximal">
    <inertial><origin xyz="0.03016 -0.00101 0.00051" rpy="0 0 0"/><mass value="0.044370598"/><inertia ixx="2.684421179e-06" ixy="0" ixz="0" iyy="1.252729884e-05" iyz="0" izz="1.252729884e-05"/></inertial>
    <collision><origin xyz="0.0275 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0115" length="0.055"/></geometry></collision>
  </link>
  <link name="thumb_medial">
    <inertial><origin xyz="0.00573 -0.00162 -0.00116" rpy="0 0 0"/><mass value="0.027110192"/><inertia ixx="1.494449334e-06" ixy="0" ixz="0" iyy="2.159213834e-06" iyz="0" izz="2.159213834e-06"/></inertial>
    <collision><origin xyz="0.0125 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0105" length="0.025"/></geometry></collision>
  </link>
  <link name="thumb_distal">
    <inertial><origin xyz="-0.00083 0.0061 0.00177" rpy="0 0 0"/><mass value="0.018179709"/><inertia ixx="1.002156459e-06" ixy="0" ixz="0" iyy="1.605495551e-06" iyz="0" izz="1.605495551e-06"/></inertial>
    <collision><origin xyz="0 0.00825 0" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.0105" length="0.0165"/></geometry></collision>
  </link>
  <joint name="thumb_abd" type="revolute">
    <origin xyz="0.062569057 0.044544548 0.080044647" rpy="0.22581 -1.083656 0.411355"/>
    <parent link="palm"/>
    <child link="thumb_base"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.261799" upper="0.261799" effort="15" velocity="3.14"/>
  </joint>
  <joint name="thumb_mcp" type="revolute">
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <parent link="thumb_base"/>
    <child link="thumb_proximal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.48353" effort="1.15" velocity="3.14"/>
  </joint>
  <joint name="thumb_pip" type="revolute">
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <parent link="thumb_proximal"/>
    <child link="thumb_medial"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.6" velocity="3.14"/>
  </joint>
  <joint name="thumb_dip" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 -1.570796327"/>
    <parent link="thumb_medial"/>
    <child link="thumb_distal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.35" velocity="3.14"/>
    <mimic joint="thumb_pip" multiplier="1" offset="0"/>
  </joint>
  <link name="index_base">
    <inertial><origin xyz="0.02749 0 0" rpy="0 0 0"/><mass value="0.0176"/><inertia ixx="1.76e-06" ixy="0" ixz="0" iyy="1.76e-06" iyz="0" izz="1.76e-06"/></inertial>
  </link>
  <link name="index_proximal">
    <inertial><origin xyz="0.03016 -0.00101 0.00051" rpy="0 0 0"/><mass value="0.044370598"/><inertia ixx="2.684421179e-06" ixy="0" ixz="0" iyy="1.252729884e-05" iyz="0" izz="1.252729884e-05"/></inertial>
    <collision><origin xyz="0.0275 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0115" length="0.055"/></geometry></collision>
  </link>
  <link name="index_medial">
    <inertial><origin xyz="0.00573 -0.00162 -0.00116" rpy="0 0 0"/><mass value="0.027110192"/><inertia ixx="1.494449334e-06" ixy="0" ixz="0" iyy="2.159213834e-06" iyz="0" izz="2.159213834e-06"/></inertial>
    <collision><origin xyz="0.0125 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0105" length="0.025"/></geometry></collision>
  </link>
  <link name="index_distal">
    <inertial><origin xyz="-0.00083 0.0061 0.00177" rpy="0 0 0"/><mass value="0.018179709"/><inertia ixx="1.002156459e-06" ixy="0" ixz="0" iyy="1.605495551e-06" iyz="0" izz="1.605495551e-06"/></inertial>
    <collision><origin xyz="0 0.00825 0" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.0105" length="0.0165"/></geometry></collision>
  </link>
  <joint name="index_abd" type="revolute">
    <origin xyz="-0.002529881 0.036800135 0.108743545" rpy="3.054326 -1.570796327 0"/>
    <parent link="palm"/>
    <child link="index_base"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.261799" upper="0.261799" effort="15" velocity="3.14"/>
  </joint>
  <joint name="index_mcp" type="revolute">
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <parent link="index_base"/>
    <child link="index_proximal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.48353" effort="1.15" velocity="3.14"/>
  </joint>
  <joint name="index_pip" type="revolute">
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <parent link="index_proximal"/>
    <child link="index_medial"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.6" velocity="3.14"/>
  </joint>
  <joint name="index_dip" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 -1.570796327"/>
    <parent link="index_medial"/>
    <child link="index_distal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.35" velocity="3.14"/>
    <mimic joint="index_pip" multiplier="1" offset="0"/>
  </joint>
  <link name="middle_base">
    <inertial><origin xyz="0.02749 0 0" rpy="0 0 0"/><mass value="0.0176"/><inertia ixx="1.76e-06" ixy="0" ixz="0" iyy="1.76e-06" iyz="0" izz="1.76e-06"/></inertial>
  </link>
  <link name="middle_proximal">
    <inertial><origin xyz="0.03016 -0.00101 0.00051" rpy="0 0 0"/><mass value="0.044370598"/><inertia ixx="2.684421179e-06" ixy="0" ixz="0" iyy="1.252729884e-05" iyz="0" izz="1.252729884e-05"/></inertial>
    <collision><origin xyz="0.0275 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0115" length="0.055"/></geometry></collision>
  </link>
  <link name="middle_medial">
    <inertial><origin xyz="0.00573 -0.00162 -0.00116" rpy="0 0 0"/><mass value="0.027110192"/><inertia ixx="1.494449334e-06" ixy="0" ixz="0" iyy="2.159213834e-06" iyz="0" izz="2.159213834e-06"/></inertial>
    <collision><origin xyz="0.0125 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0105" length="0.025"/></geometry></collision>
  </link>
  <link name="middle_distal">
    <inertial><origin xyz="-0.00083 0.0061 0.00177" rpy="0 0 0"/><mass value="0.018179709"/><inertia ixx="1.002156459e-06" ixy="0" ixz="0" iyy="1.605495551e-06" iyz="0" izz="1.605495551e-06"/></inertial>
    <collision><origin xyz="0 0.00825 0" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.0105" length="0.0165"/></geometry></collision>
  </link>
  <joint name="middle_abd" type="revolute">
    <origin xyz="-0.0037 0.01 0.119043545" rpy="3.141592654 -1.570796327 0"/>
    <parent link="palm"/>
    <child link="middle_base"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.261799" upper="0.261799" effort="15" velocity="3.14"/>
  </joint>
  <joint name="middle_mcp" type="revolute">
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <parent link="middle_base"/>
    <child link="middle_proximal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.48353" effort="1.15" velocity="3.14"/>
  </joint>
  <joint name="middle_pip" type="revolute">
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <parent link="middle_proximal"/>
    <child link="middle_medial"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.6" velocity="3.14"/>
  </joint>
  <joint name="middle_dip" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 -1.570796327"/>
    <parent link="middle_medial"/>
    <child link="middle_distal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.35" velocity="3.14"/>
    <mimic joint="middle_pip" multiplier="1" offset="0"/>
  </joint>
  <link name="ring_base">
    <inertial><origin xyz="0.02749 0 0" rpy="0 0 0"/><mass value="0.0176"/><inertia ixx="1.76e-06" ixy="0" ixz="0" iyy="1.76e-06" iyz="0" izz="1.76e-06"/></inertial>
  </link>
  <link name="ring_proximal">
    <inertial><origin xyz="0.03016 -0.00101 0.00051" rpy="0 0 0"/><mass value="0.044370598"/><inertia ixx="2.684421179e-06" ixy="0" ixz="0" iyy="1.252729884e-05" iyz="0" izz="1.252729884e-05"/></inertial>
    <collision><origin xyz="0.0275 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0115" length="0.055"/></geometry></collision>
  </link>
  <link name="ring_medial">
    <inertial><origin xyz="0.00573 -0.00162 -0.00116" rpy="0 0 0"/><mass value="0.027110192"/><inertia ixx="1.494449334e-06" ixy="0" ixz="0" iyy="2.159213834e-06" iyz="0" izz="2.159213834e-06"/></inertial>
    <collision><origin xyz="0.0125 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0105" length="0.025"/></geometry></collision>
  </link>
  <link name="ring_distal">
    <inertial><origin xyz="-0.00083 0.0061 0.00177" rpy="0 0 0"/><mass value="0.018179709"/><inertia ixx="1.002156459e-06" ixy="0" ixz="0" iyy="1.605495551e-06" iyz="0" izz="1.605495551e-06"/></inertial>
    <collision><origin xyz="0 0.00825 0" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.0105" length="0.0165"/></geometry></collision>
  </link>
  <joint name="ring_abd" type="revolute">
    <origin xyz="-0.002529881 -0.016800135 0.114043545" rpy="-3.054326 -1.570796327 0"/>
    <parent link="palm"/>
    <child link="ring_base"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.261799" upper="0.261799" effort="15" velocity="3.14"/>
  </joint>
  <joint name="ring_mcp" type="revolute">
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <parent link="ring_base"/>
    <child link="ring_proximal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.48353" effort="1.15" velocity="3.14"/>
  </joint>
  <joint name="ring_pip" type="revolute">
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <parent link="ring_proximal"/>
    <child link="ring_medial"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.6" velocity="3.14"/>
  </joint>
  <joint name="ring_dip" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 -1.570796327"/>
    <parent link="ring_medial"/>
    <child link="ring_distal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.35" velocity="3.14"/>
    <mimic joint="ring_pip" multiplier="1" offset="0"/>
  </joint>
  <link name="little_base">
    <inertial><origin xyz="0.02749 0 0" rpy="0 0 0"/><mass value="0.0176"/><inertia ixx="1.76e-06" ixy="0" ixz="0" iyy="1.76e-06" iyz="0" izz="1.76e-06"/></inertial>
  </link>
  <link name="little_proximal">
    <inertial><origin xyz="0.03016 -0.00101 0.00051" rpy="0 0 0"/><mass value="0.044370598"/><inertia ixx="2.684421179e-06" ixy="0" ixz="0" iyy="1.252729884e-05" iyz="0" izz="1.252729884e-05"/></inertial>
    <collision><origin xyz="0.0275 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0115" length="0.055"/></geometry></collision>
  </link>
  <link name="little_medial">
    <inertial><origin xyz="0.00573 -0.00162 -0.00116" rpy="0 0 0"/><mass value="0.027110192"/><inertia ixx="1.494449334e-06" ixy="0" ixz="0" iyy="2.159213834e-06" iyz="0" izz="2.159213834e-06"/></inertial>
    <collision><origin xyz="0.0125 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.0105" length="0.025"/></geometry></collision>
  </link>
  <link name="little_distal">
    <inertial><origin xyz="-0.00083 0.0061 0.00177" rpy="0 0 0"/><mass value="0.018179709"/><inertia ixx="1.002156459e-06" ixy="0" ixz="0" iyy="1.605495551e-06" iyz="0" izz="1.605495551e-06"/></inertial>
    <collision><origin xyz="0 0.00825 0" rpy="-1.570796327 0 0"/><geometry><capsule radius="0.0105" length="0.0165"/></geometry></collision>
  </link>
  <joint name="little_abd" type="revolute">
    <origin xyz="0.000971571 -0.043396306 0.095043545" rpy="-2.96706 -1.570796327 0"/>
    <parent link="palm"/>
    <child link="little_base"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.261799" upper="0.261799" effort="15" velocity="3.14"/>
  </joint>
  <joint name="little_mcp" type="revolute">
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <parent link="little_base"/>
    <child link="little_proximal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.48353" effort="1.15" velocity="3.14"/>
  </joint>
  <joint name="little_pip" type="revolute">
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <parent link="little_proximal"/>
    <child link="little_medial"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.6" velocity="3.14"/>
  </joint>
  <joint name="little_dip" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 -1.570796327"/>
    <parent link="little_medial"/>
    <child link="little_distal"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446" effort="0.35" velocity="3.14"/>
    <mimic joint="little_pip" multiplier="1" offset="0"/>
  </joint>
</robot>
