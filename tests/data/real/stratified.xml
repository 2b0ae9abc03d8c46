<scene version="3.0.0">
    <!-- written by make_scene.py: two meshes, an environment map, a thin-lens camera -->
    <integrator type="path">
        <integer name="max_depth" value="5"/>
    </integrator>

    <sensor type="thinlens">
        <float name="fov" value="40"/>
        <float name="aperture_radius" value="0.06"/>
        <float name="focus_distance" value="5.0"/>
        <transform name="to_world">
            <lookat origin="0, 1.8, 5.2" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="16"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="48"/>
            <integer name="height" value="32"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.exr"/>
        <float name="scale" value="1.0"/>
    </emitter>

    <bsdf type="roughconductor" id="metal">
        <string name="material" value="Au"/>
        <float name="alpha" value="0.2"/>
    </bsdf>
    <bsdf type="diffuse" id="clay">
        <rgb name="reflectance" value="0.6, 0.45, 0.35"/>
    </bsdf>
    <bsdf type="diffuse" id="floor">
        <rgb name="reflectance" value="0.5, 0.5, 0.5"/>
    </bsdf>

    <shape type="ply">
        <string name="filename" value="torus.ply"/>
        <ref id="metal"/>
        <transform name="to_world">
            <rotate x="1" angle="20"/>
            <translate x="-0.9" y="0.45" z="0"/>
        </transform>
    </shape>
    <shape type="obj">
        <string name="filename" value="blob.obj"/>
        <ref id="clay"/>
        <transform name="to_world">
            <scale value="0.6"/>
            <translate x="1.1" y="0.6" z="0.3"/>
        </transform>
    </shape>
    <shape type="rectangle">
        <ref id="floor"/>
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="6"/>
        </transform>
    </shape>
</scene>
