"""Animation: coarticulation tracks -> frames -> meshes, video, lip-sync outputs and glTF.
"""

from ._animate import (
    DEFAULT_SPACING_MM as DEFAULT_SPACING_MM,
    DEMO_TEXT as DEMO_TEXT,
    FRAME_MESH_FORMATS as FRAME_MESH_FORMATS,
    Animation as Animation,
    ExportResult as ExportResult,
    Pass1 as Pass1,
    animate as animate,
    check_output as check_output,
    demo as demo,
    export as export,
    interpolate_params as interpolate_params,
    pass1 as pass1,
)
from ._audio import (
    AUDIO_MAX_CHANNELS as AUDIO_MAX_CHANNELS,
    AUDIO_TOLERANCE_FRACTION as AUDIO_TOLERANCE_FRACTION,
    AUDIO_TOLERANCE_S as AUDIO_TOLERANCE_S,
    Recording as Recording,
    audio_tolerance as audio_tolerance,
    check_recording as check_recording,
    read_recording as read_recording,
)
from ._frame import AnimationFrame as AnimationFrame
from ._gltf import TONGUE_RGBA as TONGUE_RGBA, animated_glb as animated_glb
from ._lipsync import (
    BASIC_SHAPE as BASIC_SHAPE,
    LIP_LINE_Y_MM as LIP_LINE_Y_MM,
    REST_HALF_WIDTH_MM as REST_HALF_WIDTH_MM,
    REST_THICKNESS_MM as REST_THICKNESS_MM,
    SHAPE_DESCRIPTIONS as SHAPE_DESCRIPTIONS,
    SHAPE_PROTOTYPES as SHAPE_PROTOTYPES,
    SHAPES as SHAPES,
    VISEME_OF as VISEME_OF,
    VISEMES as VISEMES,
    LipShape as LipShape,
    MouthCue as MouthCue,
    VisemeTrack as VisemeTrack,
    lip_outline as lip_outline,
    lip_shape as lip_shape,
    mouth_cues as mouth_cues,
    read_mouth_cues as read_mouth_cues,
    rhubarb_json as rhubarb_json,
    rhubarb_tsv as rhubarb_tsv,
    viseme_weights as viseme_weights,
    write_mouth_cues as write_mouth_cues,
)
from ._video import (
    DEFAULT_SIZE as DEFAULT_SIZE,
    LIP_COLOR as LIP_COLOR,
    LIP_EDGE as LIP_EDGE,
    MOUTH_COLOR as MOUTH_COLOR,
    SKIN_COLOR as SKIN_COLOR,
    SKIN_EDGE as SKIN_EDGE,
    VIDEO_SUFFIXES as VIDEO_SUFFIXES,
    FrameRenderer as FrameRenderer,
    GouraudTriangles as GouraudTriangles,
    OrthoCamera as OrthoCamera,
    VideoWriter as VideoWriter,
    check_size as check_size,
    mesh_section as mesh_section,
    probe_video as probe_video,
    sagittal_face as sagittal_face,
    smooth_closed as smooth_closed,
)
