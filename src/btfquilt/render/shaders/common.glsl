// Constants shared by the shader library.

#define BTF_PI 3.14159265358979
