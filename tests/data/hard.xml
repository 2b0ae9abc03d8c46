<scene version="3.0.0">
    <!-- A small hard feature for the adaptive tests: a glass sphere focuses a small light into
         a caustic on the floor (path tracing finds it only by chance); the rest of the frame is
         lit directly, which next-event estimation makes smooth. -->
    <default name="width" value="128"/>
    <default name="height" value="64"/>

    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="0, 2.2, 3.2" target="0, 0.2, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="4"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="4"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.5, 0.5, 0.5"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="1.3, 0.35, 0.4"/>
        <float name="radius" value="0.35"/>
        <bsdf type="dielectric"/>
    </shape>

    <shape type="sphere">
        <point name="center" value="1.3, 2.5, 0.4"/>
        <float name="radius" value="0.05"/>
        <emitter type="area">
            <rgb name="radiance" value="4000, 4000, 4000"/>
        </emitter>
    </shape>

    <emitter type="constant">
        <rgb name="radiance" value="1.0, 1.0, 1.0"/>
    </emitter>
</scene>
