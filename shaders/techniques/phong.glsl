// phong: gradient-based Blinn-Phong (Levoy 1988; survey eq. 7-10):
//   s = c * (La ka + sum_l Ll (kd max(n.wi, 0) + ks max(n.h, 0)^shininess))
// with n = -grad alpha(f) / |grad alpha(f)| by central differences, h the
// normalised half vector of wi and wo. Where |grad alpha| * delta_ref is below
// kMinGradient the sample has no normal and gets the ambient term only.
// Reference: tests/reference/ (written from docs/rendering.md).
const float kMinGradient = 1e-4;

vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    vec3 radiance = frame.ambient.rgb * frame.material.x;
    vec3 g = opacityGradient(pIndex);
    float gl = length(g);
    if (gl * frame.march.w > kMinGradient) {
        vec3 n = -g / gl;
        for (uint i = 0u; i < frame.image.w; ++i) {
            vec3 wi;
            if (lights[i].position.w == 0.0) {
                wi = -lights[i].position.xyz;  // host normalises directions
            } else {
                vec3 toLight = lights[i].position.xyz - xWorld;
                float dist = length(toLight);
                if (dist < 1e-6) continue;  // light at the sample: no direction
                wi = toLight / dist;
            }
            float diffuse = frame.material.y * max(dot(n, wi), 0.0);
            vec3 h = wi + toEye;
            float hl = length(h);
            float specular = hl > 1e-6 ? frame.material.z * pow(max(dot(n, h / hl), 0.0), frame.material.w) : 0.0;
            radiance += lights[i].color.rgb * (diffuse + specular);
        }
    }
    return color * radiance;
}
