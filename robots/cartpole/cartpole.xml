<!-- A cart-pole for this project's robot-stack example: a cart on a 2 m rail, driven by a motor
     (an effort interface, as a ros2_control effort controller drives it), carrying a 0.8 m pole
     on a hinge. Its task (task.toml): keep the pole up and the cart near the rail's centre. -->
<mujoco model="cartpole">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="RK4"/>
  <default>
    <joint damping="0.05"/>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.7 1"/>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="rail" type="capsule" fromto="-1.1 0 0 1.1 0 0" size="0.02" rgba="0.3 0.3 0.3 1"/>
    <site name="centre" pos="0 0 0" size="0.01"/>
    <body name="cart" pos="0 0 0">
      <joint name="cart_slider" type="slide" axis="1 0 0" range="-1 1" limited="true"/>
      <geom name="cart" type="box" size="0.1 0.06 0.04" mass="1.0" rgba="0.2 0.4 0.8 1"/>
      <site name="cart_centre" pos="0 0 0" size="0.01"/>
      <body name="pole" pos="0 0 0">
        <joint name="pole_hinge" type="hinge" axis="0 1 0" range="-1.57 1.57" limited="true"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 0.8" size="0.025" mass="0.2" rgba="0.9 0.5 0.1 1"/>
        <site name="pole_tip" pos="0 0 0.8" size="0.01"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="cart_motor" joint="cart_slider" gear="20" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
  <sensor>
    <framepos name="tip_position" objtype="site" objname="pole_tip"/>
  </sensor>
</mujoco>
