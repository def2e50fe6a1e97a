"""The box model: one SDF template, any size and mass.

``models/box/box.sdf`` is this template rendered with the default figures
(0.40 x 0.30 x 0.15 m, 2 kg); a test keeps the two equal. The scene renders
the template again when a scenario asks for another size or mass, so the
pattern, the frames and the contact properties stay the same for every box.
"""

BOX_SDF_TEMPLATE = """\
<?xml version="1.0"?>
<!--
  The pushed box for push_servo: {sx_} m (x) by {sy_} m (y) by {sz_} m (z),
  {mass_} kg, uniform density. The body frame is at the geometric centre, so
  resting on the table (z = 0) the centre is at z = {hz} m.

  Inertia about the centre, m (b^2 + c^2) / 12 etc.:
    ixx = {mass_} ({sy_}^2 + {sz_}^2) / 12 = {ixx}
    iyy = {mass_} ({sx_}^2 + {sz_}^2) / 12 = {iyy}
    izz = {mass_} ({sx_}^2 + {sy_}^2) / 12 = {izz}

  Contact: one box collision, compliant hydroelastic, mu 0.5.

  Top-face pattern (visual only, for the camera):
    * a yellow slab {sx_} x {sy_} x 0.002 m lying on the box top (it spans
      z in [{hz}, {slab_top}]; its bottom face sits on the box top, so no two
      visible faces are coplanar and nothing z-fights);
    * a magenta square 0.07 x 0.07 x 0.001 m on the yellow slab (it spans
      z in [{slab_top}, {patch_top}]), inset 0.02 m from both edges in the
      (+x, +y) corner: centre ({px}, {py}, {pz}).

  Corner numbering (top-face corners, body frame):
    corner 0 = (+x, +y) = ( {hx},  {hy}, {hz}), the magenta corner;
    the others follow counter-clockwise seen from above (looking down -z):
    corner 1 = (-x, +y) = (-{hx},  {hy}, {hz})
    corner 2 = (-x, -y) = (-{hx}, -{hy}, {hz})
    corner 3 = (+x, -y) = ( {hx}, -{hy}, {hz})
  Frames top_centre and corner_0 .. corner_3 are on the box top (z = {hz}).
-->
<sdf version="1.9">
  <model name="box">
    <link name="box">
      <inertial>
        <pose>0 0 0 0 0 0</pose>
        <mass>{mass_}</mass>
        <inertia>
          <ixx>{ixx}</ixx><ixy>0</ixy><ixz>0</ixz>
          <iyy>{iyy}</iyy><iyz>0</iyz>
          <izz>{izz}</izz>
        </inertia>
      </inertial>
      <visual name="box_visual">
        <geometry>
          <box><size>{sx_} {sy_} {sz_}</size></box>
        </geometry>
        <material><diffuse>0.25 0.25 0.28 1</diffuse></material>
      </visual>
      <visual name="top_slab_visual">
        <pose>0 0 {slab_z} 0 0 0</pose>
        <geometry>
          <box><size>{sx_} {sy_} 0.002</size></box>
        </geometry>
        <material><diffuse>1 0.85 0 1</diffuse></material>
      </visual>
      <visual name="corner_0_patch_visual">
        <pose>{px} {py} {pz} 0 0 0</pose>
        <geometry>
          <box><size>0.07 0.07 0.001</size></box>
        </geometry>
        <material><diffuse>1 0 1 1</diffuse></material>
      </visual>
      <collision name="box_collision">
        <geometry>
          <box><size>{sx_} {sy_} {sz_}</size></box>
        </geometry>
        <drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:hydroelastic_modulus>1e6</drake:hydroelastic_modulus>
          <drake:hunt_crossley_dissipation>5</drake:hunt_crossley_dissipation>
          <drake:mesh_resolution_hint>0.05</drake:mesh_resolution_hint>
          <drake:mu_dynamic>0.5</drake:mu_dynamic>
          <drake:mu_static>0.5</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
    <frame name="top_centre" attached_to="box">
      <pose relative_to="box">0 0 {hz} 0 0 0</pose>
    </frame>
    <frame name="corner_0" attached_to="box">
      <pose relative_to="box">{hx} {hy} {hz} 0 0 0</pose>
    </frame>
    <frame name="corner_1" attached_to="box">
      <pose relative_to="box">-{hx} {hy} {hz} 0 0 0</pose>
    </frame>
    <frame name="corner_2" attached_to="box">
      <pose relative_to="box">-{hx} -{hy} {hz} 0 0 0</pose>
    </frame>
    <frame name="corner_3" attached_to="box">
      <pose relative_to="box">{hx} -{hy} {hz} 0 0 0</pose>
    </frame>
  </model>
</sdf>
"""


def _g(x: float) -> str:
    return f"{x:.6g}"


PATCH_SIDE = 0.07
PATCH_INSET = 0.02


def patch_square_in_face(*, size) -> tuple[tuple[float, float], ...]:
    """Where the magenta patch lies on the top face of a box of ``size``,
    in the face coordinates of ``BoxDetectionParams.patch_square_in_face``
    (fractions along x and y from corner 1 and corner 2): object knowledge
    for the detector."""
    sx, sy = float(size[0]), float(size[1])
    return tuple(
        ((s - PATCH_INSET - PATCH_SIDE) / s, (s - PATCH_INSET) / s)
        for s in (sx, sy)
    )


def box_sdf(*, size: list[float], mass: float) -> str:
    """The SDF text of a box of ``size`` (x, y, z in m) and ``mass`` (kg)
    with its body frame at the centre and the corner pattern on top."""
    sx, sy, sz = (float(v) for v in size)
    if min(sx, sy, sz) <= 0.1 or mass <= 0:
        raise ValueError(
            f"box size {size} and mass {mass} must be positive, sides > 0.1 m"
        )
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    patch = PATCH_SIDE
    return BOX_SDF_TEMPLATE.format(
        sx_=_g(sx),
        sy_=_g(sy),
        sz_=_g(sz),
        mass_=_g(mass),
        hx=_g(hx),
        hy=_g(hy),
        hz=_g(hz),
        ixx=repr(mass * (sy**2 + sz**2) / 12),
        iyy=repr(mass * (sx**2 + sz**2) / 12),
        izz=repr(mass * (sx**2 + sy**2) / 12),
        slab_z=_g(hz + 0.001),
        slab_top=_g(hz + 0.002),
        patch_top=_g(hz + 0.003),
        px=_g(hx - PATCH_INSET - patch / 2),
        py=_g(hy - PATCH_INSET - patch / 2),
        pz=_g(hz + 0.0025),
    )
