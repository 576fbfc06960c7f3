from .client import Client as Client
from .client import RemoteSession as RemoteSession
from .config import ServerConfig as ServerConfig
from .config import load_server_config as load_server_config
