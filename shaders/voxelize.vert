#version 450
// Attribute-less: one point per triangle; the geometry stage pulls the triangle's record itself.
void main()
{
    gl_Position = vec4(0.0);
}
