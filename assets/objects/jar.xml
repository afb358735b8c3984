<!--
  cgp object: the jar of the jar-open task (Panda + Allegro). A glass jar fixed to the table
  with a threaded lid. Each ring of the lid is 12 boxes every 30 deg around the axis, each
  turned to face it.

  Design (all SI units, radians):
    * `jar` is a MOCAP body (fixed in the world: the task puts it at a random position and
      yaw on the table at reset through mocap_pos / mocap_quat; nothing can push it). Origin
      at the bottom centre, on the table top. Body: cylinder r 0.036 m, z 0..0.072; neck:
      cylinder r 0.022 m, z 0.072..0.100 (the rim top, z_rim = 0.100). Friction 0.8.
      A visual label (contype/conaffinity 0) on the +x side shows the jar's yaw.
    * `jar_thread` (child of the jar, at the rim top): the thread follower, a tiny body with
      a hinge `jar_thread_hinge` about the jar axis (range 0..20 rad, the lower end = screwed
      shut) and a slide `jar_thread_slide` along it. The equality `jar_thread_pitch` couples
      them: slide = pitch * hinge with pitch 3 mm per turn (4.7746e-4 m/rad), so turning the
      lid counter-clockwise (seen from above, +z) raises it - a right-hand thread. Thread
      friction: damping 0.02 N m s/rad and dry friction (frictionloss) on the hinge, which
      the jar-open task sets after every physics step to a preload plus mu * r * |axial load|
      (JarOpenConfig: 0.2 N m + 0.3 * 0.0225 m * |F|, the coupling's solved force); the
      0.2 N m here is that preload, for the scene loaded without the task. The lid needs
      a firm grip and wrist torque to turn, and never spins on its own. The hinge has
      an armature of 2e-3 kg m^2: MuJoCo regularises a joint equality by the SUM of both
      joints' inverse weights (not scaled by the pitch), so a near-massless hinge (1/I ~ 1e5)
      made the coupling so soft that the lid sagged and lifted by millimetres against it;
      with 2e-3 the coupling holds to ~0.1 mm under the grip's loads. It adds a little
      flywheel inertia to the turning lid (4.5 rad/s^2 of twist needs 0.009 N m).
    * `jar_lid` is a FREE body (mass 0.035 kg), held on the thread follower by the weld
      `jar_lid_thread` (relative pose taken at qpos0, where the lid sits on the follower)
      while the thread is engaged. The task switches the weld and the pitch coupling off
      once the hinge passes the thread length (task setting, 1 turn by default): the lid
      is then an ordinary free body that can be lifted away, dropped and fall off the jar.
      Lid origin = underside of its top plate. Top plate: cylinder r 0.024 m, z 0..0.005; a
      thin wall below it (inner faces 0.023 m from the axis, outer 0.024 m, z -0.010..0); and
      the knurled grip band at the bottom (inner 0.023 m, outer 0.031 m, z -0.024..-0.010).
      The band is the only part at the full radius, so a Digit360 fingertip pressing on it
      (its dome 17 mm below the plate) keeps its housing, which stands 4 mm proud of the
      dome, clear of the lid above the band. Friction 1.2 (knurled), condim 4.
    * Clearances while engaged (screwed shut): the top plate's underside is 1 mm above the rim,
      the lid's inner faces 1 mm outside the neck, and the band's lower edge 5 mm above the
      jar body's top, so the welded lid never touches the jar. Once disengaged (risen 3 mm) a
      released lid drops onto the rim and rests there, its wall around the neck.
  The XML pose is the model's qpos0 only; the task poses everything at reset.
-->
<mujoco model="jar">
  <default>
    <default class="jar_glass">
      <geom type="cylinder" friction="0.8 0.005 0.0001" condim="4" solref="0.01 1" rgba="0.75 0.85 0.9 1"/>
    </default>
    <default class="jar_lid">
      <geom friction="1.2 0.005 0.0001" condim="4" solref="0.01 1" rgba="0.75 0.2 0.15 1"/>
    </default>
  </default>
  <worldbody>
    <body name="jar" mocap="true" pos="0.55 0.10 0.75">
      <geom name="jar_body" class="jar_glass" size="0.036 0.036" pos="0 0 0.036"/>
      <geom name="jar_neck" class="jar_glass" size="0.022 0.014" pos="0 0 0.086"/>
      <geom name="jar_label" type="box" size="0.002 0.018 0.02" pos="0.0352 0 0.036"
            contype="0" conaffinity="0" rgba="0.95 0.9 0.3 1"/>
      <body name="jar_thread" pos="0 0 0.100">
        <inertial pos="0 0 0" mass="0.005" diaginertia="1e-6 1e-6 1e-6"/>
        <joint name="jar_thread_hinge" type="hinge" axis="0 0 1" range="0 20"
               frictionloss="0.2" damping="0.02" armature="2e-3"
               solreffriction="0.004 1" solimpfriction="0.99 0.999 0.001"/>
        <joint name="jar_thread_slide" type="slide" axis="0 0 1" range="-0.001 0.02"/>
      </body>
    </body>

    <body name="jar_lid" pos="0.55 0.10 0.851">
      <freejoint name="jar_lid_free"/>
      <inertial pos="0 0 -0.006" mass="0.035" diaginertia="1.1e-5 1.1e-5 1.7e-5"/>
      <geom name="jar_lid_top" class="jar_lid" type="cylinder" size="0.024 0.0025" pos="0 0 0.0025"/>
      <geom name="jar_lid_wall_00" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="0.02350 0.00000 -0.005" quat="1.000000 0 0 0.000000"/>
      <geom name="jar_lid_wall_01" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="0.02035 0.01175 -0.005" quat="0.965926 0 0 0.258819"/>
      <geom name="jar_lid_wall_02" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="0.01175 0.02035 -0.005" quat="0.866025 0 0 0.500000"/>
      <geom name="jar_lid_wall_03" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="0.00000 0.02350 -0.005" quat="0.707107 0 0 0.707107"/>
      <geom name="jar_lid_wall_04" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="-0.01175 0.02035 -0.005" quat="0.500000 0 0 0.866025"/>
      <geom name="jar_lid_wall_05" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="-0.02035 0.01175 -0.005" quat="0.258819 0 0 0.965926"/>
      <geom name="jar_lid_wall_06" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="-0.02350 0.00000 -0.005" quat="0.000000 0 0 1.000000"/>
      <geom name="jar_lid_wall_07" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="-0.02035 -0.01175 -0.005" quat="-0.258819 0 0 0.965926"/>
      <geom name="jar_lid_wall_08" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="-0.01175 -0.02035 -0.005" quat="-0.500000 0 0 0.866025"/>
      <geom name="jar_lid_wall_09" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="-0.00000 -0.02350 -0.005" quat="-0.707107 0 0 0.707107"/>
      <geom name="jar_lid_wall_10" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="0.01175 -0.02035 -0.005" quat="-0.866025 0 0 0.500000"/>
      <geom name="jar_lid_wall_11" class="jar_lid" type="box" size="0.0005 0.0063 0.005" pos="0.02035 -0.01175 -0.005" quat="-0.965926 0 0 0.258819"/>
      <geom name="jar_lid_band_00" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="0.02700 0.00000 -0.017" quat="1.000000 0 0 0.000000"/>
      <geom name="jar_lid_band_01" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="0.02338 0.01350 -0.017" quat="0.965926 0 0 0.258819"/>
      <geom name="jar_lid_band_02" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="0.01350 0.02338 -0.017" quat="0.866025 0 0 0.500000"/>
      <geom name="jar_lid_band_03" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="0.00000 0.02700 -0.017" quat="0.707107 0 0 0.707107"/>
      <geom name="jar_lid_band_04" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="-0.01350 0.02338 -0.017" quat="0.500000 0 0 0.866025"/>
      <geom name="jar_lid_band_05" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="-0.02338 0.01350 -0.017" quat="0.258819 0 0 0.965926"/>
      <geom name="jar_lid_band_06" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="-0.02700 0.00000 -0.017" quat="0.000000 0 0 1.000000"/>
      <geom name="jar_lid_band_07" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="-0.02338 -0.01350 -0.017" quat="-0.258819 0 0 0.965926"/>
      <geom name="jar_lid_band_08" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="-0.01350 -0.02338 -0.017" quat="-0.500000 0 0 0.866025"/>
      <geom name="jar_lid_band_09" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="-0.00000 -0.02700 -0.017" quat="-0.707107 0 0 0.707107"/>
      <geom name="jar_lid_band_10" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="0.01350 -0.02338 -0.017" quat="-0.866025 0 0 0.500000"/>
      <geom name="jar_lid_band_11" class="jar_lid" type="box" size="0.004 0.0081 0.007" pos="0.02338 -0.01350 -0.017" quat="-0.965926 0 0 0.258819"/>
      <geom name="jar_lid_mark" type="box" size="0.010 0.003 0.0005" pos="0.012 0 0.0052"
            contype="0" conaffinity="0" rgba="0.95 0.95 0.95 1"/>
    </body>
  </worldbody>

  <equality>
    <joint name="jar_thread_pitch" joint1="jar_thread_slide" joint2="jar_thread_hinge"
           polycoef="0 4.7746e-4 0 0 0" solref="0.004 1" solimp="0.99 0.999 0.001"/>
    <weld name="jar_lid_thread" body1="jar_lid" body2="jar_thread" solref="0.004 1" solimp="0.99 0.999 0.001"/>
  </equality>
</mujoco>
