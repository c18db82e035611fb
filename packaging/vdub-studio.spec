# PyInstaller spec of the desktop bundle (run by packaging/build.sh; see docs/install.md).
# One folder, dist/vdub-studio/, with the executable dist/vdub-studio/vdub-studio.
import os
from pathlib import Path

from PyInstaller.utils.hooks import collect_data_files, collect_dynamic_libs, collect_submodules

ROOT = Path(SPECPATH).parent
FACE_MODEL = os.environ["VDUB_BUNDLE_FACE_MODEL"]      # verified by build.sh
COMMIT_FILE = os.environ["VDUB_BUNDLE_COMMIT_FILE"]

datas = [
    (FACE_MODEL, "models"),
    (COMMIT_FILE, "vdub_studio"),
    (str(ROOT / "resources"), "resources"),   # icon, default preferences (core/resources.py reads it there)
    (str(ROOT / "packaging" / "vdub-studio.desktop"), "share"),
]
# the speech model (the aligner's US English model); the 27 MB trigram LM is never loaded
datas += [d for d in collect_data_files("pocketsphinx") if not d[0].endswith("en-us.lm.bin")]
datas += collect_data_files("mediapipe", includes=["**/*.binarypb", "**/*.tflite", "**/*.txt"])
datas += collect_data_files("praatio") + collect_data_files("c2pa") + collect_data_files("pyvista")
binaries = collect_dynamic_libs("c2pa") + collect_dynamic_libs("pocketsphinx") + collect_dynamic_libs("mediapipe")

hiddenimports = (collect_submodules("vdub_studio") + collect_submodules("pocketsphinx")
                 + ["vtkmodules.all", "vtkmodules.qt.QVTKRenderWindowInteractor", "pyvistaqt"])

# not used by VDub Studio: test tools, other GUI toolkits, notebook stacks, unused Qt modules
excludes = [
    "tkinter", "_tkinter", "IPython", "jupyter", "notebook", "pytest", "_pytest", "pytestqt", "pytest_xvfb",
    "importlinter", "grimp", "PyInstaller", "setuptools", "pip", "wx", "gi", "PyQt5", "PyQt6", "PySide2",
    "sympy", "pandas", "tensorflow", "jax", "torch",
    "PySide6.QtWebEngineCore", "PySide6.QtWebEngineWidgets", "PySide6.QtWebEngineQuick", "PySide6.QtQuick",
    "PySide6.QtQuick3D", "PySide6.QtQml", "PySide6.QtPdf", "PySide6.QtPdfWidgets", "PySide6.QtDesigner",
    "PySide6.QtHelp", "PySide6.QtSql", "PySide6.QtTest", "PySide6.QtNetworkAuth", "PySide6.QtBluetooth",
    "PySide6.QtNfc", "PySide6.QtPositioning", "PySide6.QtLocation", "PySide6.QtSensors", "PySide6.QtSerialPort",
    "PySide6.QtCharts", "PySide6.QtDataVisualization", "PySide6.Qt3DCore", "PySide6.QtMultimedia",
    "PySide6.QtRemoteObjects", "PySide6.QtScxml", "PySide6.QtTextToSpeech", "PySide6.QtWebSockets",
    "PySide6.QtUiTools", "PySide6.QtConcurrent", "PySide6.QtDBus", "PySide6.QtXml",
    "matplotlib.backends.backend_tkagg", "matplotlib.backends._backend_tk",
]

# vdub_studio ships its .py beside the archive: the inspector reads the parameters' #: comments
# (inspect.getsource), which a frozen module without source cannot give
a = Analysis([str(ROOT / "packaging" / "launcher.py")], pathex=[str(ROOT)], binaries=binaries, datas=datas,
             hiddenimports=hiddenimports, excludes=excludes, noarchive=False,
             module_collection_mode={"vdub_studio": "pyz+py"})
pyz = PYZ(a.pure)
exe = EXE(pyz, a.scripts, [], exclude_binaries=True, name="vdub-studio", console=True, strip=False, upx=False)
coll = COLLECT(exe, a.binaries, a.datas, strip=False, upx=False, name="vdub-studio")
