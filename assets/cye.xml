<!--
  The Cye personal robot (Probotics, 1999) towing its vacuum wagon.

  Dimensions from ../shared/DESIGN.md (public Map-N-Zap sources and the Cye FAQ):
  chassis 0.41 m wide x 0.25 m deep, ~4.1 kg, wheel base 0.394 m, wheel diameter 0.13 m,
  top speed 0.91 m/s (= 14 rad/s at the wheel); the vacuum wagon is hitched behind, 0.45 m
  from hitch to end and 0.39 m wide. Frame: x forward, y left, z up; the body origin is the
  midpoint of the wheel axle on the floor.

  The real Cye has no range sensors: it notices obstacles from its wheels (speed drops while
  the motors push hard), so the model exposes wheel encoders, wheel speeds and motor effort.
  The furnished room is added by cye.envs.world from a room file in assets/rooms/.
-->
<mujoco model="cye">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.004" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag warmstart="enable"/>
  </option>
  <size memory="4M"/>

  <visual>
    <global offwidth="640" offheight="480" azimuth="90" elevation="-50"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.72 0.62 0.48" rgb2="0.66 0.56 0.42"
             width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="12 10" reflectance="0.05"/>
    <material name="cye_yellow" rgba="0.95 0.78 0.1 1"/>
    <material name="tyre" rgba="0.1 0.1 0.1 1"/>
    <material name="wagon" rgba="0.35 0.38 0.42 1"/>
  </asset>

  <default>
    <default class="cye">
      <geom contype="1" conaffinity="1" condim="3" friction="1.0 0.005 0.0001"/>
      <default class="wheel">
        <geom type="cylinder" material="tyre" contype="0" conaffinity="1"/>
        <joint type="hinge" axis="0 1 0" damping="0.005" armature="0.0005"/>
      </default>
      <default class="tread">
        <!-- where the tyre meets the floor: a 1 mm wide rubber band in the wheel's mid-plane -->
        <geom type="cylinder" size="0.065 0.0005" contype="0" conaffinity="2" group="3"
              friction="1.2 0.005 0.0001" solref="0.008 1" mass="0"/>
      </default>
      <default class="wagon_wheel">
        <!-- the wagon's two small wheels: they roll freely ahead (the hinge's friction loss,
             0.016 N m on a 2 cm wheel, is the nozzle's drag: 1.6 N in all) and grip sideways
             only up to the low friction of a hard wheel on the floor, so the wagon falls back in
             line behind the robot as a trailer does, and a spin in place swings it round
             without dragging the drive wheels sideways -->
        <joint type="hinge" axis="0 1 0" damping="0.001" armature="0.0001" frictionloss="0.016"/>
        <geom type="cylinder" size="0.02 0.004" zaxis="0 1 0" condim="3" priority="1"
              friction="0.15 0.005 0.0001" contype="0" conaffinity="2" rgba="0.2 0.2 0.2 1"
              mass="0.02"/>
      </default>
      <default class="caster">
        <!-- a ball caster: frictionless contact, so it neither drives nor steers -->
        <geom type="sphere" condim="1" priority="1" rgba="0.6 0.6 0.6 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- the floor sits on its own static body, so that "touching the world body" means
         touching walls or furniture (the env's collision sensors rely on it) -->
    <body name="floor_body">
      <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="2" conaffinity="3"/>
    </body>

    <body name="cye" pos="0 0 0">
      <freejoint name="root"/>
      <geom name="chassis" class="cye" type="box" size="0.125 0.205 0.045" pos="0 0 0.085"
            material="cye_yellow" mass="0.01"/>
      <!-- battery and motors sit ahead of the axle, so the robot rests on its front caster -->
      <geom name="ballast" type="box" size="0.05 0.15 0.02" pos="0.015 0 0.07" mass="3.59"
            contype="0" conaffinity="0" group="3"/>
      <geom name="lid" class="cye" type="cylinder" size="0.09 0.01" pos="0.01 0 0.135"
            rgba="0.85 0.85 0.8 1" mass="0.05"/>
      <geom name="front_caster" class="caster" size="0.02" pos="0.095 0 0.02" mass="0.05"/>
      <site name="chassis_centre" pos="0 0 0.085"/>

      <body name="left_wheel" pos="0 0.197 0.065">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_tyre" class="wheel" size="0.065 0.011" zaxis="0 1 0" mass="0.2"/>
        <geom name="left_tread" class="tread" zaxis="0 1 0"/>
      </body>
      <body name="right_wheel" pos="0 -0.197 0.065">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_tyre" class="wheel" size="0.065 0.011" zaxis="0 1 0" mass="0.2"/>
        <geom name="right_tread" class="tread" zaxis="0 1 0"/>
      </body>

      <!-- the towed vacuum wagon on a vertical hitch pin at the chassis' rear edge -->
      <body name="wagon" pos="-0.125 0 0">
        <!-- yaw is the towing articulation; a little pitch lets the wagon rest on its own wheels -->
        <joint name="hitch" type="hinge" axis="0 0 1" range="-2.3 2.3" damping="0.05"/>
        <joint name="hitch_pitch" type="hinge" axis="0 1 0" range="-0.3 0.3" damping="0.05"/>
        <geom name="tongue" class="cye" type="box" size="0.04 0.025 0.012" pos="-0.04 0 0.07"
              material="wagon" mass="0.05"/>
        <geom name="canister" class="cye" type="box" size="0.185 0.195 0.055" pos="-0.265 0 0.085"
              material="wagon" mass="1.0"/>
        <geom name="nozzle" class="cye" type="box" size="0.03 0.15 0.012" pos="-0.265 0 0.02"
              rgba="0.15 0.15 0.15 1" contype="0" conaffinity="0" mass="0.02"/>
        <site name="nozzle" pos="-0.265 0 0.01"/>
        <!-- on two wheels: a sled on skids (its drag opposing its whole motion) fell back in
             line only over metres, its nozzle running off the robot's track meanwhile -->
        <body name="wagon_left_wheel" pos="-0.30 0.175 0.02">
          <joint name="wagon_left_wheel" class="wagon_wheel"/>
          <geom name="wagon_left_tyre" class="wagon_wheel"/>
        </body>
        <body name="wagon_right_wheel" pos="-0.30 -0.175 0.02">
          <joint name="wagon_right_wheel" class="wagon_wheel"/>
          <geom name="wagon_right_tyre" class="wagon_wheel"/>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- the wagon may swing close to the wheels; the real hitch keeps them apart -->
    <exclude body1="left_wheel" body2="wagon"/>
    <exclude body1="right_wheel" body2="wagon"/>
  </contact>

  <actuator>
    <!-- velocity servos on the wheels; forcerange is the motors' torque limit (effort) -->
    <velocity name="left_motor" joint="left_wheel" kv="0.6" ctrlrange="-14 14" forcerange="-0.6 0.6"/>
    <velocity name="right_motor" joint="right_wheel" kv="0.6" ctrlrange="-14 14" forcerange="-0.6 0.6"/>
  </actuator>

  <sensor>
    <jointpos name="left_encoder" joint="left_wheel"/>
    <jointpos name="right_encoder" joint="right_wheel"/>
    <jointvel name="left_speed" joint="left_wheel"/>
    <jointvel name="right_speed" joint="right_wheel"/>
    <actuatorfrc name="left_effort" actuator="left_motor"/>
    <actuatorfrc name="right_effort" actuator="right_motor"/>
  </sensor>
</mujoco>
