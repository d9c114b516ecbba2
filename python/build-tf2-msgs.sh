#!/usr/bin/env bash
# Builds tf2_msgs/msg/TFMessage for rclpy into a venv that has the ros-kilted-* wheels
# (the registry has no tf2_msgs wheel). Needs cc and c++ only: no cmake, no ROS install.
#   build-tf2-msgs.sh VENV
set -euo pipefail
V="$(cd "$1" && pwd)"; py="$V/bin/python"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
site="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
mkdir -p "$work/idl/msg"
printf 'geometry_msgs/TransformStamped[] transforms\n' > "$work/TFMessage.msg"
AMENT_PREFIX_PATH="$V" "$py" - "$work" <<'PY'
import pathlib, sys, importlib.metadata as m
from rosidl_adapter.msg import convert_msg_to_idl
w = pathlib.Path(sys.argv[1])
(w / 'msgsrc' / 'msg').mkdir(parents=True)
(w / 'msgsrc' / 'msg' / 'TFMessage.msg').write_text((w / 'TFMessage.msg').read_text())
idl = convert_msg_to_idl(w / 'msgsrc', 'tf2_msgs', pathlib.Path('msg/TFMessage.msg'), w / 'idl' / 'msg')
eps = {}
for g in ('type_extensions', 'typesupport_extensions'):
    # the wheels register each entry point twice (egg-info and dist-info): the CLI refuses that
    for ep in m.entry_points(group='rosidl_cli.command.generate.' + g):
        eps[(g, ep.name)] = ep
inc = [str(pathlib.Path(sys.prefix) / 'share')]
for g, n in [('type_extensions', 'c'), ('type_extensions', 'py'), ('typesupport_extensions', 'c'),
             ('typesupport_extensions', 'fastrtps_c'), ('typesupport_extensions', 'introspection_c')]:
    eps[(g, n)].load()(n).generate('tf2_msgs', [f'{w / "idl"}:msg/TFMessage.idl'], inc, w / 'out' / f'{g[:2]}_{n}')
PY
o="$work/out"; mkdir -p "$work/inc/tf2_msgs"
for d in "$o"/*; do (cd "$d" && find . -name '*.h' -exec cp --parents {} "$work/inc/tf2_msgs/" \;); done
INC=(-I"$work/inc" -I"$V/include"); for d in "$V"/include/*/; do INC+=(-I"$d"); done
INC+=(-I"$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')" -I"$("$py" -c 'import numpy; print(numpy.get_include())')")
L=(-L"$V/lib" -Wl,-rpath,"$V/lib")
lib="$V/lib"; pkg="$site/tf2_msgs"; mkdir -p "$pkg/msg"
cc -shared -fPIC -O1 "${INC[@]}" "$o"/ty_c/msg/detail/tf_message__{functions,description,type_support}.c \
  -o "$lib/libtf2_msgs__rosidl_generator_c.so" "${L[@]}" -lgeometry_msgs__rosidl_generator_c -lrosidl_runtime_c -lrcutils
cc -shared -fPIC -O1 "${INC[@]}" "$o"/ty_introspection_c/msg/detail/tf_message__type_support.c \
  -o "$lib/libtf2_msgs__rosidl_typesupport_introspection_c.so" "${L[@]}" -ltf2_msgs__rosidl_generator_c \
  -lgeometry_msgs__rosidl_typesupport_introspection_c -lrosidl_typesupport_introspection_c -lrosidl_runtime_c
c++ -shared -fPIC -O1 -std=c++17 "${INC[@]}" "$o"/ty_fastrtps_c/msg/detail/tf_message__type_support_c.cpp \
  -o "$lib/libtf2_msgs__rosidl_typesupport_fastrtps_c.so" "${L[@]}" -ltf2_msgs__rosidl_generator_c \
  -lgeometry_msgs__rosidl_typesupport_fastrtps_c -lgeometry_msgs__rosidl_generator_c -lrosidl_typesupport_fastrtps_c -lfastcdr -lrosidl_runtime_c -lrmw
c++ -shared -fPIC -O1 -std=c++17 "${INC[@]}" "$o"/ty_c/msg/tf_message__type_support.cpp \
  -o "$lib/libtf2_msgs__rosidl_typesupport_c.so" "${L[@]}" -ltf2_msgs__rosidl_generator_c -lrosidl_typesupport_c -lrosidl_runtime_c
cc -shared -fPIC -O1 "${INC[@]}" "$o"/ty_py/msg/_tf_message_s.c -o "$lib/libtf2_msgs__rosidl_generator_py.so" "${L[@]}" \
  -ltf2_msgs__rosidl_generator_c -lgeometry_msgs__rosidl_generator_py -lgeometry_msgs__rosidl_generator_c -lrosidl_runtime_c -lrcutils
cp "$o"/ty_py/msg/*.py "$pkg/msg/"; : > "$pkg/__init__.py"
for ts in rosidl_typesupport_c rosidl_typesupport_fastrtps_c rosidl_typesupport_introspection_c; do
  cc -shared -fPIC -O1 "${INC[@]}" "$o/ty_py/_tf2_msgs_s.ep.$ts.c" -o "$pkg/tf2_msgs_s__$ts.so" "${L[@]}" \
    -ltf2_msgs__rosidl_generator_py -ltf2_msgs__$ts -ltf2_msgs__rosidl_generator_c -lrosidl_runtime_c
done
echo "tf2_msgs built into $pkg"
