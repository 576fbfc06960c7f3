from .page import build_figure as build_figure
from .page import write_page as write_page
from .scene import Scene as Scene
from .scene import load_scene as load_scene
