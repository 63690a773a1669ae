"""What a Blender scene or a video shows, as numbers and files, without bpy: drawing layout and
video encoding. Above mission."""
